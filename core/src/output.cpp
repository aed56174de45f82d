#include "quadtrack/output.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

#include <atomic>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace quadtrack {

const char* csvHeader() {
  return "t,x,y,z,vx,vy,vz,phi,theta,psi,phi_dot,theta_dot,psi_dot,x_ref,y_ref,z_ref,phi_ref,"
         "theta_ref,psi_ref,omega1,omega2,omega3,omega4,U1,U2,U3,U4";
}

namespace {
void put(std::string& out, double v) {
  if (std::isnan(v)) return;  // empty cell
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
}  // namespace

std::string samplesToCsv(const std::vector<Sample>& samples) {
  std::string out;
  out.reserve(64 + samples.size() * 27 * 12);
  out += csvHeader();
  out += '\n';
  // State order in the file: positions, velocities, angles, rates.
  constexpr int order[12] = {ix::x,   ix::y,     ix::z,   ix::vx,   ix::vy,     ix::vz,
                             ix::phi, ix::theta, ix::psi, ix::dphi, ix::dtheta, ix::dpsi};
  for (const Sample& s : samples) {
    put(out, s.t);
    for (int i : order) {
      out += ',';
      put(out, s.s[i]);
    }
    for (int i = 0; i < 3; ++i) {
      out += ',';
      put(out, s.pos_ref[i]);
    }
    for (int i = 0; i < 3; ++i) {
      out += ',';
      put(out, s.euler_ref[i]);
    }
    for (int i = 0; i < 4; ++i) {
      out += ',';
      put(out, s.omega[i]);
    }
    for (int i = 0; i < 4; ++i) {
      out += ',';
      put(out, s.U[i]);
    }
    out += '\n';
  }
  return out;
}

namespace {
namespace fs = std::filesystem;

std::string errnoText(int e) {
  return std::strerror(e ? e : EIO);
}

/// Writes all of `content` to fd; 0 or the errno of the call that failed.
int writeAll(int fd, const std::string& content) {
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

/// Writes content to a new, named temporary beside `path` and flushes it; returns its name in
/// `temp` or the reason. With O_TMPFILE the data is written to an unnamed file that only gets a
/// name once complete, so an interrupted write leaves nothing.
std::string stageTemp(const std::string& path, const std::string& content, std::string& temp) {
  const std::string dir = folderOf(path);
  const std::string base = fs::path(path).filename().string();
  static std::atomic<unsigned> counter{0};
  temp = (fs::path(dir) /
          ("." + base + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++)))
             .string();
  int fd = -1;
  bool unnamed = false;
#ifdef O_TMPFILE
  fd = ::open(dir.c_str(), O_TMPFILE | O_WRONLY | O_CLOEXEC, 0644);
  unnamed = fd >= 0;
#endif
  if (fd < 0) fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return "cannot create a file in '" + dir + "': " + errnoText(errno);
  int e = writeAll(fd, content);
  if (!e && ::fsync(fd) != 0) e = errno;
  if (!e && unnamed) {
    // Give the complete file its temporary name (the rename to the target follows).
    const std::string self = "/proc/self/fd/" + std::to_string(fd);
    if (::linkat(AT_FDCWD, self.c_str(), AT_FDCWD, temp.c_str(), AT_SYMLINK_FOLLOW) != 0) e = errno;
  }
  if (::close(fd) != 0 && !e) e = errno;
  if (e) {
    if (!unnamed) ::unlink(temp.c_str());
    temp.clear();
    return "writing '" + path + "' failed: " + errnoText(e);
  }
  return {};
}
}  // namespace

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
    staged_.push_back({path, "", std::move(content)});
    return {};
  }
  std::string temp;
  if (const std::string why = stageTemp(path, content, temp); !why.empty()) return why;
  staged_.push_back({path, temp, {}});
  return {};
}

std::string OutputTransaction::commit() {
  for (Staged& s : staged_) {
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
  for (const Staged& s : staged_)
    if (!s.temp.empty()) ::unlink(s.temp.c_str());
}

std::string writeFileAtomic(const std::string& path, const std::string& content) {
  OutputTransaction t;
  if (const std::string why = t.stage(path, content); !why.empty()) return why;
  return t.commit();
}

}  // namespace quadtrack
