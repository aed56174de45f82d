#include "quadtrack/output.h"

#include "quadtrack/shortest_double.h"

#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <system_error>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <unistd.h>

namespace quadtrack {

const char* csvHeader() {
  return "t,x,y,z,vx,vy,vz,phi,theta,psi,phi_dot,theta_dot,psi_dot,x_ref,y_ref,z_ref,phi_ref,"
         "theta_ref,psi_ref,omega1,omega2,omega3,omega4,U1,U2,U3,U4";
}

CsvColumns CsvColumns::forRun(const Scenario& s) {
  auto of = [](const Scenario& d) {
    return CsvColumns{d.environment.windActive(), d.plantVehicle().hasMotorDynamics(),
                      d.sensors.active()};
  };
  CsvColumns c = of(s);
  // The events in time order, each on top of the ones before (as the run applies them).
  Scenario cur = s;
  for (const ScenarioEvent& e : s.eventsByTime()) {
    try {
      cur = applyChanges(cur, e.set, "event");
    } catch (const InputError&) {
      continue;  // refused at its tick too
    }
    c = c | of(cur);
  }
  return c;
}

std::string csvHeader(const CsvColumns& c) {
  std::string h = csvHeader();
  if (c.wind) h += ",wind_x,wind_y,wind_z";
  if (c.rotor_commands) h += ",omega_cmd1,omega_cmd2,omega_cmd3,omega_cmd4";
  if (c.measured)
    h += ",x_meas,y_meas,z_meas,vx_meas,vy_meas,vz_meas,phi_meas,theta_meas,psi_meas,"
         "phi_dot_meas,theta_dot_meas,psi_dot_meas";
  return h;
}

namespace {
/// Writes one cell at p (nothing for NaN: an empty cell) and returns the end: the shortest form
/// that reads back to the same double, at most 24 characters, the bytes of std::to_chars
/// (writeShortest, 1.5-1.9x faster than libstdc++'s to_chars on a run's values).
char* put(char* p, double v) {
  if (std::isnan(v)) return p;
  return writeShortest(p, v);
}
}  // namespace

const char* predictionCsvHeader() {
  return "t,j,x,y,z";
}

void appendPredictionRows(std::string& out, const MpcPrediction& pr) {
  char row[5 * 33 + 1];
  for (Eigen::Index j = 0; j < pr.pos_m.cols(); ++j) {
    char* p = put(row, pr.t);
    *p++ = ',';
    p = std::to_chars(p, p + 12, static_cast<long>(j)).ptr;
    for (int i = 0; i < 3; ++i) {
      *p++ = ',';
      p = put(p, pr.pos_m(i, j));
    }
    *p++ = '\n';
    out.append(row, static_cast<std::size_t>(p - row));
  }
}

namespace {
/// Writes one row of `n` cells at p with `cell(p, column, value)` (which returns the cell's
/// end) and returns the row's end, after its newline.
template <class Cell>
char* formatCells(char* p, const double* cells, int n, Cell&& cell) {
  p = cell(p, 0, cells[0]);
  for (int k = 1; k < n; ++k) {
    *p++ = ',';
    p = cell(p, k, cells[k]);
  }
  *p++ = '\n';
  return p;
}
}  // namespace

void csvCells(const Sample& s, const CsvColumns& c, double* cells) {
  // In file order: t, positions, velocities, angles, rates, the position and angle references,
  // the rotor speeds, U1..U4 (27 values), then the extra columns (at most 19 more).
  constexpr int order[12] = {ix::x,   ix::y,     ix::z,   ix::vx,   ix::vy,     ix::vz,
                             ix::phi, ix::theta, ix::psi, ix::dphi, ix::dtheta, ix::dpsi};
  double* p = cells;
  *p++ = s.t;
  for (int i : order)
    *p++ = s.s[i];
  for (int i = 0; i < 3; ++i)
    *p++ = s.pos_ref[i];
  for (int i = 0; i < 3; ++i)
    *p++ = s.euler_ref[i];
  for (int i = 0; i < 4; ++i)
    *p++ = s.omega[i];
  for (int i = 0; i < 4; ++i)
    *p++ = s.U[i];
  if (c.wind)
    for (int i = 0; i < 3; ++i)
      *p++ = s.wind[i];
  if (c.rotor_commands)
    for (int i = 0; i < 4; ++i)
      *p++ = s.omega_cmd[i];
  if (c.measured)
    for (int i : order)
      *p++ = s.meas[i];
}

void appendCsvCells(std::vector<double>& cells, const Sample& s, const CsvColumns& c) {
  const std::size_t at = cells.size();
  cells.resize(at + static_cast<std::size_t>(c.count()));
  csvCells(s, c, cells.data() + at);
}

void appendCsvRow(std::string& out, const Sample& s, const CsvColumns& c) {
  // The row is formatted on the stack and appended once: one copy per row instead of 27 small
  // appends (which cost more than the number formatting itself).
  double cells[kCsvMaxCells];
  csvCells(s, c, cells);
  char row[kCsvMaxCells * 33 + 1];
  char* const end =
      formatCells(row, cells, c.count(), [](char* p, int, double v) { return put(p, v); });
  out.append(row, end);
}

CsvRowWriter::CsvRowWriter(const CsvColumns& columns) : columns_(columns) {
  const std::uint64_t nan = std::bit_cast<std::uint64_t>(std::numeric_limits<double>::quiet_NaN());
  for (std::uint64_t& b : bits_)
    b = nan;
}

void CsvRowWriter::append(std::string& out, const Sample& s) {
  double cells[kCsvMaxCells];
  csvCells(s, columns_, cells);
  appendCells(out, cells);
}

void CsvRowWriter::appendCells(std::string& out, const double* cells) {
  const int prev = current_;
  current_ ^= 1;
  // Everything the cells need, by value: the stores of the digits (chars) may alias any memory
  // to the compiler, and members read through `this` would be loaded again after each cell.
  char* const row = row_[current_];
  const char* const before = row_[prev];
  std::uint64_t* const bits_before = bits_;
  std::uint16_t* const offset = offset_[current_];
  const std::uint16_t* const offset_before = offset_[prev];
  std::uint8_t* const length = length_[current_];
  const std::uint8_t* const length_before = length_[prev];
  // Each cell's text: the row's decimals found first, 8 values at a time, where the CPU has
  // AVX-512 (repeated values too: a lane costs less than choosing the cells); one by one, as
  // writeShortest finds them, where it has not (a batch without lanes was 5 % slower there).
  const bool batched = detail::shortestBatchVectorised();
  if (batched) prepareShortest(cells, columns_.count(), batch_);
  const ShortestBatch& batch = batch_;
  const auto cell = [=, &batch](char* p, int column, double v) {
    const std::uint64_t bits = std::bit_cast<std::uint64_t>(v);
    offset[column] = static_cast<std::uint16_t>(p - row);
    if (bits == bits_before[column]) {
      // A fixed size (two vector moves; the cell is at most 24 characters, and a row has room
      // for 32 after any cell's start), then the length.
      std::memcpy(p, before + offset_before[column], 32);
      return p + (length[column] = length_before[column]);
    }
    bits_before[column] = bits;
    char* const end = std::isnan(v) ? p
                      : batched     ? writePrepared(p, v, batch, column)
                                    : writeShortest(p, v);
    length[column] = static_cast<std::uint8_t>(end - p);
    return end;
  };
  char* const end = formatCells(row, cells, columns_.count(), cell);
  out.append(row, end);
}

std::string samplesToCsv(const std::vector<Sample>& samples, const CsvColumns& c) {
  std::string out;
  out.reserve(64 + samples.size() * static_cast<std::size_t>(c.count()) * 12);
  out += csvHeader(c);
  out += '\n';
  CsvRowWriter rows(c);
  for (const Sample& s : samples)
    rows.append(out, s);
  return out;
}

namespace {
namespace fs = std::filesystem;

std::string errnoText(int e) {
  return std::strerror(e ? e : EIO);
}

/// Writes all of `content` to fd; 0 or the errno of the call that failed.
int writeAll(int fd, std::string_view content) {
  const char* p = content.data();
  std::size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    if (n == 0) return ENOSPC;
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  return 0;
}

/// Writes all of `pieces` to fd in order, 64 of them a call (writev, whose IOV_MAX is 1024 on
/// Linux); 0 or the errno of the call that failed.
int writeAllPieces(int fd, std::span<const std::string_view> pieces) {
  constexpr std::size_t kMaxIov = 64;
  std::size_t first = 0, skip = 0;  // the piece and the bytes of it already written
  while (first < pieces.size()) {
    iovec iov[kMaxIov];
    int n = 0;
    for (std::size_t i = first; i < pieces.size() && n < static_cast<int>(kMaxIov); ++i, ++n) {
      const std::size_t from = i == first ? skip : 0;
      iov[n].iov_base = const_cast<char*>(pieces[i].data() + from);
      iov[n].iov_len = pieces[i].size() - from;
    }
    const ssize_t wrote = ::writev(fd, iov, n);
    if (wrote < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    if (wrote == 0) {
      std::size_t left = 0;
      for (int i = 0; i < n; ++i)
        left += iov[i].iov_len;
      if (left != 0) return ENOSPC;
      first += static_cast<std::size_t>(n);  // empty pieces only: on to the next ones
      skip = 0;
      continue;
    }
    auto done = static_cast<std::size_t>(wrote);
    while (first < pieces.size() && done >= pieces[first].size() - skip) {
      done -= pieces[first].size() - skip;
      ++first;
      skip = 0;
    }
    skip += done;
  }
  return 0;
}

/// True when `path` exists and is not a regular file (following symlinks): write it in place.
bool isSpecialTarget(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode);
}

std::string folderOf(const std::string& path) {
  const fs::path p(path);
  return p.has_parent_path() ? p.parent_path().string() : std::string(".");
}

std::string writeInPlace(const std::string& path, const std::string& content) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) return "cannot open '" + path + "' for writing: " + errnoText(errno);
  const int e = writeAll(fd, content);
  const int c = ::close(fd) == 0 ? 0 : errno;
  if (e || c) return "writing '" + path + "' failed: " + errnoText(e ? e : c);
  return {};
}

/// Removes what earlier, killed processes left of our named temporaries for `base` in `dir`
/// (".BASE.tmp-PID-N" whose PID no longer runs). Only needed where O_TMPFILE is missing.
void removeStaleTemps(const std::string& dir, const std::string& base) {
  const std::string prefix = "." + base + ".tmp-";
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    long pid = 0;
    const char* first = name.data() + prefix.size();
    const auto r = std::from_chars(first, name.data() + name.size(), pid);
    if (r.ec != std::errc() || r.ptr == first || *r.ptr != '-' || pid <= 0) continue;
    if (pid == ::getpid() || ::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    ::unlink(it->path().c_str());
  }
}

/// Opens a temporary beside `path` for writing. With O_TMPFILE the file has no name until it is
/// complete, so an interrupted write leaves nothing; without it, a named ".BASE.tmp-PID-N" (and
/// the stale ones of killed processes are removed first).
std::string openTemp(const std::string& path, int& fd, bool& unnamed, std::string& temp) {
  const std::string dir = folderOf(path);
  const std::string base = fs::path(path).filename().string();
  static std::atomic<unsigned> counter{0};
  temp = (fs::path(dir) /
          ("." + base + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++)))
             .string();
  fd = -1;
  unnamed = false;
#ifdef O_TMPFILE
  fd = ::open(dir.c_str(), O_TMPFILE | O_WRONLY | O_CLOEXEC, 0644);
  unnamed = fd >= 0;
#endif
  if (fd < 0) {
    removeStaleTemps(dir, base);
    fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  }
  if (fd < 0) return "cannot create a file in '" + dir + "': " + errnoText(errno);
  return {};
}

/// Flushes a complete temporary to disk and gives it its name (the rename to the target
/// follows); closes it. Returns the errno of the call that failed, or 0.
int finishTemp(int fd, bool unnamed, const std::string& temp) {
  int e = ::fsync(fd) != 0 ? errno : 0;
  if (!e && unnamed) {
    const std::string self = "/proc/self/fd/" + std::to_string(fd);
    if (::linkat(AT_FDCWD, self.c_str(), AT_FDCWD, temp.c_str(), AT_SYMLINK_FOLLOW) != 0) e = errno;
  }
  if (::close(fd) != 0 && !e) e = errno;
  return e;
}

std::atomic<detail::DataSyncCall> g_data_sync{nullptr};  // nullptr: ::fdatasync
}  // namespace

/// Flushes a streamed temporary to the device while it is still being written, on a thread of
/// its own, every kEvery bytes (fdatasync), so that the commit's fsync waits for the last piece
/// only. `sync_file_range` alone starts the writeback but not the device's own flush: on this
/// VM's disk (a file of the host), the commit's fsync of a 20 MB CSV written over 22 ms still
/// took ~11 ms with it, ~1 ms with this (the writes were not slowed). The writers do not wait
/// for it. Its first error is kept, returned to the next append (the run stops, as on a full
/// disk) and reported by stop(): the kernel reports a writeback error once per open file, so
/// the commit's fsync on the same descriptor may not see it again.
class DataSyncer {
 public:
  static constexpr long long kEvery = 2ll << 20;
  explicit DataSyncer(int fd) : fd_(fd), thread_([this] { loop(); }) {}
  ~DataSyncer() { stop(); }
  DataSyncer(const DataSyncer&) = delete;
  DataSyncer& operator=(const DataSyncer&) = delete;
  /// `total` bytes have been appended so far (called by the writers, one at a time). Returns
  /// the errno of a flush that failed (0 while all is well), so that the writers stop at once
  /// instead of streaming on to a device that has failed.
  int wrote(long long total) {
    std::lock_guard lock(m_);
    if (total - requested_ >= kEvery) {
      requested_ = total;
      cv_.notify_one();
    }
    return error_;
  }
  /// Waits for a flush in progress and ends the thread; returns the first flush's errno (0).
  int stop() {
    {
      std::lock_guard lock(m_);
      stop_ = true;
    }
    cv_.notify_one();
    if (thread_.joinable()) thread_.join();
    return error_;
  }

 private:
  void loop() {
    std::unique_lock lock(m_);
    for (;;) {
      cv_.wait(lock, [&] { return stop_ || requested_ > synced_; });
      if (stop_) return;
      const long long target = requested_;
      lock.unlock();
      const detail::DataSyncCall sync = g_data_sync.load(std::memory_order_acquire);
      const int e = (sync != nullptr ? sync(fd_) : ::fdatasync(fd_)) == 0 ? 0 : errno;
      lock.lock();
      synced_ = target;
      if (e != 0) {
        error_ = e;
        return;  // reported by the next append and at the commit
      }
    }
  }
  const int fd_;
  std::mutex m_;
  std::condition_variable cv_;
  long long requested_ = 0, synced_ = 0;
  bool stop_ = false;
  int error_ = 0;
  std::thread thread_;  // last: started once the members above exist
};

std::string OutputTransaction::checkWritable(const std::string& path) {
  if (path.empty()) return "empty file name";
  std::error_code ec;
  if (fs::is_directory(path, ec)) return "'" + path + "' is a directory";
  if (isSpecialTarget(path)) {
    if (::access(path.c_str(), W_OK) != 0)
      return "cannot write '" + path + "': " + errnoText(errno);
    return {};
  }
  const std::string dir = folderOf(path);
  if (!fs::is_directory(dir, ec)) return "the folder '" + dir + "' does not exist";
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    return "cannot create files in '" + dir + "': " + errnoText(errno);
  return {};
}

std::string OutputTransaction::stage(const std::string& path, std::string content) {
  if (const std::string why = checkWritable(path); !why.empty()) return why;
  for (const Staged& s : staged_)
    if (s.path == path) return "'" + path + "' is the target of two outputs";
  if (isSpecialTarget(path)) {
    Staged s;
    s.path = path;
    s.content = std::move(content);
    staged_.push_back(std::move(s));
    return {};
  }
  std::size_t handle = 0;
  if (std::string why = open(path, handle); !why.empty()) return why;
  if (std::string why = append(handle, content); !why.empty()) return why;
  return finish(staged_[handle]);
}

std::string OutputTransaction::open(const std::string& path, std::size_t& handle) {
  if (const std::string why = checkWritable(path); !why.empty()) return why;
  for (const Staged& s : staged_)
    if (s.path == path) return "'" + path + "' is the target of two outputs";
  Staged s;
  s.path = path;
  if (isSpecialTarget(path)) {
    s.fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (s.fd < 0) return "cannot open '" + path + "' for writing: " + errnoText(errno);
    s.in_place = true;
  } else if (std::string why = openTemp(path, s.fd, s.unnamed, s.temp); !why.empty()) {
    return why;
  } else {
    try {
      s.syncer = std::make_shared<DataSyncer>(s.fd);
    } catch (const std::system_error&) {
      // No thread to spare: the commit's fsync flushes everything, as it did before the syncer.
    }
  }
  handle = staged_.size();
  staged_.push_back(std::move(s));
  return {};
}

std::string OutputTransaction::append(std::size_t handle, std::string_view data) {
  return append(handle, std::span<const std::string_view>(&data, 1));
}

std::string OutputTransaction::append(std::size_t handle,
                                      std::span<const std::string_view> pieces) {
  Staged& s = staged_.at(handle);
  if (s.fd < 0) return "'" + s.path + "' is not open for writing";
  if (const int e = pieces.size() == 1 ? writeAll(s.fd, pieces[0]) : writeAllPieces(s.fd, pieces))
    return "writing '" + s.path + "' failed: " + errnoText(e);
  std::size_t bytes = 0;
  for (const std::string_view p : pieces)
    bytes += p.size();
#ifdef SYNC_FILE_RANGE_WRITE
  // Start writing this piece to disk now, without waiting: the fsync at commit then waits only
  // for the rest (a streamed CSV is durable sooner and its commit is shorter). Advisory: an
  // error here is not one of the file's (the fsync reports those).
  // In pieces of at least 1 MB: a request per streamed batch (~130 kB) made a run logged
  // every millisecond 10 % slower on ext4.
  s.written += static_cast<long long>(bytes);
  if (!s.in_place && s.written - s.synced >= kSyncBytes) {
    (void)::sync_file_range(s.fd, s.synced, static_cast<off_t>(s.written - s.synced),
                            SYNC_FILE_RANGE_WRITE);
    s.synced = s.written;
  }
#else
  s.written += static_cast<long long>(bytes);
#endif
  if (s.syncer)
    if (const int e = s.syncer->wrote(s.written))
      return "writing '" + s.path + "' failed: " + errnoText(e);
  return {};
}

std::string OutputTransaction::finish(Staged& s) {
  if (s.fd < 0) return {};
  const int fd = s.fd;
  // The flushes so far first (their thread uses the descriptor): an error they saw is the file's.
  const int flush_error = s.syncer ? s.syncer->stop() : 0;
  s.syncer.reset();
  if (flush_error != 0) {
    ::close(fd);
    s.fd = -1;
    if (!s.unnamed) ::unlink(s.temp.c_str());
    s.temp.clear();
    return "writing '" + s.path + "' failed: " + errnoText(flush_error);
  }
  s.fd = -1;
  if (s.in_place) {
    if (::close(fd) != 0) return "writing '" + s.path + "' failed: " + errnoText(errno);
    return {};
  }
  if (const int e = finishTemp(fd, s.unnamed, s.temp)) {
    if (!s.unnamed) ::unlink(s.temp.c_str());
    s.temp.clear();
    return "writing '" + s.path + "' failed: " + errnoText(e);
  }
  s.unnamed = false;  // it has its temporary name now
  return {};
}

std::string OutputTransaction::commit() {
  // First every stream is completed and flushed (where a full disk shows), then the targets are
  // replaced: a failure before the renames leaves every target as it was.
  for (Staged& s : staged_)
    if (std::string why = finish(s); !why.empty()) return why;
  for (Staged& s : staged_) {
    if (s.in_place) continue;
    if (s.temp.empty()) {
      if (const std::string why = writeInPlace(s.path, s.content); !why.empty()) return why;
      continue;
    }
    if (::rename(s.temp.c_str(), s.path.c_str()) != 0) {
      const int e = errno;
      return "cannot replace '" + s.path + "': " + errnoText(e);
    }
    s.temp.clear();
  }
  staged_.clear();
  return {};
}

OutputTransaction::~OutputTransaction() {
  for (Staged& s : staged_) {
    s.syncer.reset();              // its thread ends before the descriptor closes
    if (s.fd >= 0) ::close(s.fd);  // an unnamed temporary vanishes with its descriptor
    if (!s.temp.empty() && !(s.fd >= 0 && s.unnamed)) ::unlink(s.temp.c_str());
  }
}

void detail::setDataSyncForTesting(DataSyncCall call) {
  g_data_sync.store(call, std::memory_order_release);
}

std::string writeFileAtomic(const std::string& path, const std::string& content) {
  OutputTransaction t;
  if (const std::string why = t.stage(path, content); !why.empty()) return why;
  return t.commit();
}

}  // namespace quadtrack
