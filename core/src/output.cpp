#include "quadtrack/output.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

#if defined(__unix__)
#include <unistd.h>
#endif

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

std::string writeFileAtomic(const std::string& path, const std::string& content) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  if (path.empty()) return "empty file name";
  std::error_code ec;
  if (fs::is_directory(target, ec)) return "'" + path + "' is a directory";
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const fs::path tmp = dir / ("." + target.filename().string() + ".tmp-" +
#if defined(__unix__)
                              std::to_string(::getpid())
#else
                              std::string("0")
#endif
                             );
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return "cannot create a file in '" + dir.string() + "': " + std::strerror(errno);
  const bool wrote = std::fwrite(content.data(), 1, content.size(), f) == content.size();
  const int err_write = errno;
  bool flushed = std::fflush(f) == 0;
#if defined(__unix__)
  flushed = flushed && ::fsync(fileno(f)) == 0;
#endif
  const bool closed = std::fclose(f) == 0;
  if (!wrote || !flushed || !closed) {
    fs::remove(tmp, ec);
    return "writing '" + path + "' failed: " + std::strerror(err_write ? err_write : EIO);
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    const std::string why = ec.message();
    fs::remove(tmp, ec);
    return "cannot replace '" + path + "': " + why;
  }
  return {};
}

}  // namespace quadtrack
