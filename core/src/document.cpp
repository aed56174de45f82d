#include "quadtrack/document.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

namespace quadtrack::doc {

// ---------------------------------------------------------------------------------------------
// Document
// ---------------------------------------------------------------------------------------------

void Document::heading(int level, std::string text) {
  Block b;
  b.kind = Block::Kind::kHeading;
  b.level = std::clamp(level, 1, 3);
  b.text = std::move(text);
  blocks.push_back(std::move(b));
}

void Document::paragraph(std::string text) {
  Block b;
  b.kind = Block::Kind::kParagraph;
  b.text = std::move(text);
  blocks.push_back(std::move(b));
}

void Document::list(std::vector<std::string> items) {
  Block b;
  b.kind = Block::Kind::kList;
  b.items = std::move(items);
  blocks.push_back(std::move(b));
}

void Document::table(Table t) {
  Block b;
  b.kind = Block::Kind::kTable;
  b.table = std::move(t);
  blocks.push_back(std::move(b));
}

void Document::figure(Figure f) {
  Block b;
  b.kind = Block::Kind::kFigure;
  b.figure = std::move(f);
  blocks.push_back(std::move(b));
}

void Document::code(std::string summary, std::string text) {
  Block b;
  b.kind = Block::Kind::kCode;
  b.summary = std::move(summary);
  b.text = std::move(text);
  blocks.push_back(std::move(b));
}

// ---------------------------------------------------------------------------------------------
// Numbers
// ---------------------------------------------------------------------------------------------

std::string formatNumber(double v, int digits) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  if (v == 0) return "0";
  std::array<char, 64> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v, std::chars_format::general,
                               std::clamp(digits, 1, 17));
  return std::string(buf.data(), r.ptr);
}

namespace {

/// Fixed-point with one decimal: coordinates of the drawings.
std::string fixed1(double v) {
  if (!std::isfinite(v)) v = 0;
  if (std::abs(v) < 0.05) v = 0;  // no "-0.0"
  std::array<char, 64> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v, std::chars_format::fixed, 1);
  std::string s(buf.data(), r.ptr);
  if (s.size() > 2 && s.compare(s.size() - 2, 2, ".0") == 0) s.resize(s.size() - 2);
  return s;
}

std::string fixed3(double v) {
  std::array<char, 64> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v, std::chars_format::fixed, 3);
  return std::string(buf.data(), r.ptr);
}

}  // namespace

std::vector<double> niceTicks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(std::isfinite(lo) && std::isfinite(hi)) || !(hi > lo)) return ticks;
  target = std::max(target, 2);
  const double raw = (hi - lo) / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = p;
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * p;
    if (step >= raw) break;
  }
  const double first = std::ceil(lo / step - 1e-9);
  for (double k = first;; k += 1) {
    double t = k * step;
    if (t > hi + step * 1e-9) break;
    if (std::abs(t) < step * 1e-9) t = 0;
    ticks.push_back(t);
    if (ticks.size() > 50) break;  // cannot happen with a finite range; a guard
  }
  return ticks;
}

std::vector<std::size_t> decimateMinMax(const std::vector<double>& x, const std::vector<double>& y,
                                        std::size_t columns) {
  const std::size_t n = std::min(x.size(), y.size());
  std::vector<std::size_t> keep;
  if (n == 0) return keep;
  columns = std::max<std::size_t>(columns, 1);
  if (n <= 2 * columns + 2) {
    keep.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      keep[i] = i;
    return keep;
  }
  const double x0 = x.front(), x1 = x[n - 1];
  const double width = (x1 > x0) ? (x1 - x0) : 1.0;
  keep.push_back(0);
  std::size_t i = 1;
  while (i + 1 < n) {
    const std::size_t col = std::min<std::size_t>(
        columns - 1, static_cast<std::size_t>((x[i] - x0) / width * static_cast<double>(columns)));
    std::size_t lo = i, hi = i;
    std::size_t j = i;
    for (; j + 1 < n; ++j) {
      const std::size_t c = std::min<std::size_t>(
          columns - 1,
          static_cast<std::size_t>((x[j] - x0) / width * static_cast<double>(columns)));
      if (c != col) break;
      if (y[j] < y[lo]) lo = j;
      if (y[j] > y[hi]) hi = j;
    }
    if (lo == hi) {
      keep.push_back(lo);
    } else {
      keep.push_back(std::min(lo, hi));
      keep.push_back(std::max(lo, hi));
    }
    i = j;
  }
  keep.push_back(n - 1);
  return keep;
}

// ---------------------------------------------------------------------------------------------
// Text: UTF-8 to the PDF's WinAnsi, and Helvetica's advance widths
// ---------------------------------------------------------------------------------------------

namespace {

/// Advance widths of Helvetica for ASCII 32..126 (units of 1/1000 em; the base font's metrics).
constexpr std::array<std::uint16_t, 95> kHelvetica = {
    278,  278, 355, 556, 556, 889, 667, 191, 333, 333, 389, 584, 278, 333, 278, 278,  // ' '../
    556,  556, 556, 556, 556, 556, 556, 556, 556, 556, 278, 278, 584, 584, 584, 556,  // 0..?
    1015, 667, 667, 722, 722, 667, 611, 778, 722, 278, 500, 667, 556, 833, 722, 778,  // @..O
    667,  778, 722, 667, 611, 722, 667, 944, 667, 667, 611, 278, 278, 278, 469, 556,  // P.._
    333,  556, 556, 500, 556, 556, 278, 556, 556, 222, 222, 500, 222, 833, 556, 556,  // `..o
    556,  556, 333, 500, 278, 556, 500, 722, 500, 500, 500, 334, 260, 334, 584};      // p..~

enum class Font { kRegular, kBold, kItalic, kMono };

/// The text in WinAnsi (CP-1252) bytes: ASCII and Latin-1 as they are, typographic dashes,
/// quotes and the bullet at their CP-1252 codes, Greek letters and mathematical symbols spelt out.
std::string toWinAnsi(const std::string& utf8) {
  std::string out;
  out.reserve(utf8.size());
  std::size_t i = 0;
  while (i < utf8.size()) {
    const auto c = static_cast<unsigned char>(utf8[i]);
    std::uint32_t cp = 0;
    int len = 1;
    if (c < 0x80) {
      cp = c;
    } else if ((c >> 5) == 0x6 && i + 1 < utf8.size()) {
      cp = ((c & 0x1Fu) << 6) | (static_cast<unsigned char>(utf8[i + 1]) & 0x3Fu);
      len = 2;
    } else if ((c >> 4) == 0xE && i + 2 < utf8.size()) {
      cp = ((c & 0x0Fu) << 12) | ((static_cast<unsigned char>(utf8[i + 1]) & 0x3Fu) << 6) |
           (static_cast<unsigned char>(utf8[i + 2]) & 0x3Fu);
      len = 3;
    } else if ((c >> 3) == 0x1E && i + 3 < utf8.size()) {
      cp = 0x10000;  // outside the BMP: not representable
      len = 4;
    } else {
      cp = '?';
    }
    i += static_cast<std::size_t>(len);
    if (cp < 0x80) {
      if (cp >= 0x20 || cp == '\n') out += static_cast<char>(cp);
      continue;
    }
    if (cp >= 0xA0 && cp <= 0xFF) {
      out += static_cast<char>(cp);
      continue;
    }
    switch (cp) {
      case 0x2013:
        out += '\x96';
        break;
      case 0x2014:
        out += '\x97';
        break;
      case 0x2022:
        out += '\x95';
        break;
      case 0x2026:
        out += '\x85';
        break;
      case 0x2018:
        out += '\x91';
        break;
      case 0x2019:
        out += '\x92';
        break;
      case 0x201C:
        out += '\x93';
        break;
      case 0x201D:
        out += '\x94';
        break;
      case 0x2212:
        out += '-';
        break;
      case 0x2264:
        out += "<=";
        break;
      case 0x2265:
        out += ">=";
        break;
      case 0x2248:
        out += "~";
        break;
      case 0x2260:
        out += "!=";
        break;
      case 0x2192:
        out += "->";
        break;
      case 0x2190:
        out += "<-";
        break;
      case 0x221A:
        out += "sqrt";
        break;
      case 0x221E:
        out += "inf";
        break;
      case 0x2070:
        out += "^0";
        break;
      case 0x2074:
        out += "^4";
        break;
      case 0x207B:
        out += "^-";
        break;
      case 0x03B1:
        out += "alpha";
        break;
      case 0x03B2:
        out += "beta";
        break;
      case 0x03B3:
        out += "gamma";
        break;
      case 0x0393:
        out += "Gamma";
        break;
      case 0x03B4:
        out += "delta";
        break;
      case 0x0394:
        out += "Delta";
        break;
      case 0x03B5:
        out += "epsilon";
        break;
      case 0x03B7:
        out += "eta";
        break;
      case 0x03B8:
        out += "theta";
        break;
      case 0x03BB:
        out += "lambda";
        break;
      case 0x03BC:
        out += '\xB5';
        break;
      case 0x03BD:
        out += "nu";
        break;
      case 0x03C0:
        out += "pi";
        break;
      case 0x03C1:
        out += "rho";
        break;
      case 0x03C3:
        out += "sigma";
        break;
      case 0x03C4:
        out += "tau";
        break;
      case 0x03C6:
      case 0x03D5:
        out += "phi";
        break;
      case 0x03C8:
        out += "psi";
        break;
      case 0x03C9:
        out += "omega";
        break;
      case 0x03A9:
        out += "Omega";
        break;
      case 0x0307:
      case 0x0308:
        break;  // combining dots (x-dot): dropped
      default:
        if (cp >= 0x2080 && cp <= 0x2089)
          out += static_cast<char>('0' + (cp - 0x2080));  // subscript digits
        else
          out += '?';
    }
  }
  return out;
}

double charWidth(unsigned char c, Font f) {
  if (f == Font::kMono) return 600;
  double w = 556;
  if (c >= 32 && c <= 126) {
    w = kHelvetica[c - 32];
  } else {
    switch (c) {
      case 0xB0:
        w = 400;
        break;  // degree
      case 0xB1:
        w = 584;
        break;  // plus-minus
      case 0xD7:
        w = 584;
        break;  // multiplication
      case 0x95:
        w = 350;
        break;  // bullet
      case 0x96:
        w = 556;
        break;  // en dash
      case 0x97:
        w = 1000;
        break;  // em dash
      case 0x85:
        w = 1000;
        break;  // ellipsis
      case 0x91:
      case 0x92:
        w = 222;
        break;
      case 0x93:
      case 0x94:
        w = 333;
        break;
      case 0xB2:
      case 0xB3:
      case 0xB9:
        w = 333;
        break;
      default:
        break;
    }
  }
  return f == Font::kBold ? w * 1.07 : w;  // Helvetica-Bold runs about 7 % wider
}

/// Width in points of WinAnsi text at `size`.
double textWidth(const std::string& ansi, double size, Font f) {
  double w = 0;
  for (const char c : ansi)
    w += charWidth(static_cast<unsigned char>(c), f);
  return w * size / 1000.0;
}

/// Greedy line breaking of WinAnsi text at spaces (a word wider than the line is split).
std::vector<std::string> wrap(const std::string& ansi, double width, double size, Font f) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start <= ansi.size()) {
    const std::size_t nl = std::min(ansi.find('\n', start), ansi.size());
    const std::string para = ansi.substr(start, nl - start);
    std::string line;
    std::size_t p = 0;
    while (p < para.size()) {
      std::size_t q = para.find(' ', p);
      if (q == std::string::npos) q = para.size();
      std::string word = para.substr(p, q - p);
      const std::string candidate = line.empty() ? word : line + " " + word;
      if (textWidth(candidate, size, f) <= width || line.empty()) {
        if (line.empty() && textWidth(word, size, f) > width) {
          // Split a word that cannot fit on any line.
          std::string part;
          for (const char c : word) {
            if (textWidth(part + c, size, f) > width && !part.empty()) {
              lines.push_back(part);
              part.clear();
            }
            part += c;
          }
          line = part;
        } else {
          line = candidate;
        }
      } else {
        lines.push_back(line);
        line = word;
      }
      p = q + 1;
    }
    lines.push_back(line);
    start = nl + 1;
  }
  return lines;
}

// ---------------------------------------------------------------------------------------------
// Canvas: what a plot is drawn on (SVG or a PDF content stream)
// ---------------------------------------------------------------------------------------------

struct Pt {
  double x, y;
};

class Canvas {
 public:
  virtual ~Canvas() = default;
  virtual void polyline(const std::vector<Pt>& pts, const std::string& colour, double width,
                        bool dashed) = 0;
  /// `fill` empty: outline only; `stroke` empty: fill only.
  virtual void rect(double x, double y, double w, double h, const std::string& stroke,
                    const std::string& fill) = 0;
  /// anchor: -1 start, 0 middle, 1 end; `y` is the baseline; vertical: rotated 90 degrees
  /// counter-clockwise about (x, y).
  virtual void text(double x, double y, const std::string& utf8, double size, int anchor,
                    bool vertical = false, const std::string& colour = "#222222",
                    Font font = Font::kRegular) = 0;
};

const std::array<const char*, 6> kPalette = {"#1f6fb4", "#d62728", "#2ca02c",
                                             "#9467bd", "#ff7f0e", "#555555"};

std::string paletteColour(int i) {
  return kPalette[static_cast<std::size_t>(std::abs(i)) % kPalette.size()];
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool valid() const { return lo <= hi; }
  /// A flat range is opened around its value (a signal that stays at 0 reads as 0 in [-1, 1]).
  void openFlat() {
    if (!valid()) {
      lo = -1;
      hi = 1;
      return;
    }
    const double span = hi - lo;
    const double mag = std::max(std::abs(lo), std::abs(hi));
    if (span <= 1e-12 * std::max(mag, 1e-300) || span == 0) {
      const double half = mag > 0 ? std::max(0.1 * mag, 1e-12) : 1.0;
      lo -= half;
      hi += half;
    }
  }
};

void drawLegend(Canvas& c, const Plot& p, double right, double top) {
  if (p.series.size() < 2) return;
  double w = 0;
  for (const Series& s : p.series)
    w = std::max(w, textWidth(toWinAnsi(s.label), 7.5, Font::kRegular));
  w += 26;
  const double h = 4 + 10.0 * static_cast<double>(p.series.size());
  const double x = right - w - 4, y = top + 4;
  c.rect(x, y, w, h, "#bbbbbb", "#ffffff");
  for (std::size_t i = 0; i < p.series.size(); ++i) {
    const Series& s = p.series[i];
    const double yy = y + 9 + 10.0 * static_cast<double>(i);
    c.polyline({{x + 4, yy - 2.5}, {x + 18, yy - 2.5}}, paletteColour(s.colour), 1.4, s.dashed);
    c.text(x + 22, yy, s.label, 7.5, -1);
  }
}

/// Splits a curve at non-finite points into drawable runs.
void drawCurve(Canvas& c, const std::vector<Pt>& pts, const std::vector<bool>& ok,
               const Series& s) {
  // A curve that stays on one point (a set point in space) is drawn as a cross.
  double lo_x = 1e300, hi_x = -1e300, lo_y = 1e300, hi_y = -1e300;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!ok[i]) continue;
    lo_x = std::min(lo_x, pts[i].x);
    hi_x = std::max(hi_x, pts[i].x);
    lo_y = std::min(lo_y, pts[i].y);
    hi_y = std::max(hi_y, pts[i].y);
  }
  if (lo_x <= hi_x && hi_x - lo_x < 0.5 && hi_y - lo_y < 0.5) {
    const double x = 0.5 * (lo_x + hi_x), y = 0.5 * (lo_y + hi_y);
    c.polyline({{x - 4, y - 4}, {x + 4, y + 4}}, paletteColour(s.colour), 1.4, false);
    c.polyline({{x - 4, y + 4}, {x + 4, y - 4}}, paletteColour(s.colour), 1.4, false);
    return;
  }
  std::vector<Pt> run;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (ok[i]) {
      run.push_back(pts[i]);
    } else {
      if (run.size() > 1) c.polyline(run, paletteColour(s.colour), 1.2, s.dashed);
      run.clear();
    }
  }
  if (run.size() > 1) c.polyline(run, paletteColour(s.colour), 1.2, s.dashed);
}

void drawLines(Canvas& c, const Plot& p, double x0, double y0, double w, double h) {
  const double left = x0 + 50, right = x0 + w - 8;
  const double top = y0 + (p.title.empty() ? 6 : 18), bottom = y0 + h - 30;
  if (!p.title.empty()) c.text(x0 + w / 2, y0 + 11, p.title, 9, 0, false, "#222222", Font::kBold);
  Range rx, ry;
  for (const Series& s : p.series)
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      rx.add(s.x[i]);
      ry.add(s.y[i]);
    }
  rx.openFlat();
  ry.openFlat();
  if (!p.equal_axes) {
    const double pad = 0.05 * (ry.hi - ry.lo);
    ry.lo -= pad;
    ry.hi += pad;
  } else {
    // One scale for both axes: the shorter range grows about its centre.
    const double pad = 0.05 * std::max(rx.hi - rx.lo, ry.hi - ry.lo);
    rx.lo -= pad;
    rx.hi += pad;
    ry.lo -= pad;
    ry.hi += pad;
    const double sx = (rx.hi - rx.lo) / (right - left), sy = (ry.hi - ry.lo) / (bottom - top);
    const double s = std::max(sx, sy);
    const double cx = 0.5 * (rx.lo + rx.hi), cy = 0.5 * (ry.lo + ry.hi);
    rx.lo = cx - 0.5 * s * (right - left);
    rx.hi = cx + 0.5 * s * (right - left);
    ry.lo = cy - 0.5 * s * (bottom - top);
    ry.hi = cy + 0.5 * s * (bottom - top);
  }
  auto X = [&](double v) { return left + (v - rx.lo) / (rx.hi - rx.lo) * (right - left); };
  auto Y = [&](double v) { return bottom - (v - ry.lo) / (ry.hi - ry.lo) * (bottom - top); };
  // Grid and tick labels.
  const int xt = std::max(3, static_cast<int>((right - left) / 70));
  const int yt = std::max(3, static_cast<int>((bottom - top) / 35));
  for (const double t : niceTicks(rx.lo, rx.hi, xt)) {
    c.polyline({{X(t), top}, {X(t), bottom}}, "#e4e4e4", 0.6, false);
    c.text(X(t), bottom + 10, formatNumber(t, 6), 7.5, 0);
  }
  for (const double t : niceTicks(ry.lo, ry.hi, yt)) {
    c.polyline({{left, Y(t)}, {right, Y(t)}}, "#e4e4e4", 0.6, false);
    c.text(left - 3, Y(t) + 2.5, formatNumber(t, 6), 7.5, 1);
  }
  c.rect(left, top, right - left, bottom - top, "#555555", "");
  if (!p.x_label.empty()) c.text(0.5 * (left + right), bottom + 22, p.x_label, 8, 0);
  if (!p.y_label.empty()) c.text(x0 + 9, 0.5 * (top + bottom), p.y_label, 8, 0, true);
  // Curves, decimated to what the width can show.
  const auto columns = static_cast<std::size_t>(std::max(1.0, right - left));
  // Drawn last to first: the first series (the flown one) ends on top of its reference.
  for (auto it = p.series.rbegin(); it != p.series.rend(); ++it) {
    const Series& s = *it;
    // A time plot keeps each column's extremes; a path (x not monotone, a top view) keeps
    // every k-th point.
    const std::size_t n = std::min(s.x.size(), s.y.size());
    bool monotone = true;
    for (std::size_t i = 1; i < n && monotone; ++i)
      monotone = !(s.x[i] < s.x[i - 1]);
    std::vector<std::size_t> keep;
    if (monotone) {
      keep = decimateMinMax(s.x, s.y, columns);
    } else {
      const std::size_t stride = std::max<std::size_t>(1, n / 1500);
      for (std::size_t i = 0; i < n; i += stride)
        keep.push_back(i);
      if (n > 0 && keep.back() != n - 1) keep.push_back(n - 1);
    }
    std::vector<Pt> pts;
    std::vector<bool> ok;
    pts.reserve(keep.size());
    for (const std::size_t i : keep) {
      const bool finite = std::isfinite(s.x[i]) && std::isfinite(s.y[i]);
      pts.push_back({finite ? X(s.x[i]) : 0, finite ? Y(s.y[i]) : 0});
      ok.push_back(finite);
    }
    drawCurve(c, pts, ok, s);
  }
  drawLegend(c, p, right, top);
}

void drawIsometric(Canvas& c, const Plot& p, double x0, double y0, double w, double h) {
  if (!p.title.empty()) c.text(x0 + w / 2, y0 + 11, p.title, 9, 0, false, "#222222", Font::kBold);
  Range r[3];
  for (const Series& s : p.series) {
    const std::size_t n = std::min({s.x.size(), s.y.size(), s.z.size()});
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || !std::isfinite(s.z[i])) continue;
      r[0].add(s.x[i]);
      r[1].add(s.y[i]);
      r[2].add(s.z[i]);
    }
  }
  for (Range& q : r)
    q.openFlat();
  // Each axis scaled to [0, 1] (as MATLAB's plot3 does by default), then seen from azimuth
  // -55 degrees (from the +x, -y side) and 28 degrees above the floor: far from the box's
  // diagonals, so a straight climb from one corner to the opposite one stays visible, and
  // square on to the thesis's tilted circle (its plane x/r + z/a = const).
  const double az = -55.0 * M_PI / 180.0, el = 28.0 * M_PI / 180.0;
  const double rx = -std::sin(az), ry = std::cos(az);  // screen right
  const double ux = -std::cos(az) * std::sin(el), uy = -std::sin(az) * std::sin(el),
               uz = std::cos(el);  // screen up
  auto proj = [&](double X, double Y, double Z) {
    return Pt{rx * X + ry * Y, ux * X + uy * Y + uz * Z};
  };
  double umin = 1e9, umax = -1e9, vmin = 1e9, vmax = -1e9;
  for (int k = 0; k < 8; ++k) {
    const Pt q = proj(k & 1, (k >> 1) & 1, (k >> 2) & 1);
    umin = std::min(umin, q.x);
    umax = std::max(umax, q.x);
    vmin = std::min(vmin, q.y);
    vmax = std::max(vmax, q.y);
  }
  const double top = y0 + (p.title.empty() ? 14 : 26), bottom = y0 + h - 26;
  const double left = x0 + 38, right = x0 + w - 30;
  const double s = std::min((right - left) / (umax - umin), (bottom - top) / (vmax - vmin));
  const double cu = 0.5 * (left + right), cv = 0.5 * (top + bottom);
  const double mu = 0.5 * (umin + umax), mv = 0.5 * (vmin + vmax);
  auto P = [&](double X, double Y, double Z) {
    const Pt q = proj(X, Y, Z);
    return Pt{cu + s * (q.x - mu), cv - s * (q.y - mv)};
  };
  auto norm = [&](int a, double v) { return (v - r[a].lo) / (r[a].hi - r[a].lo); };
  // The box: the floor, the three far vertical edges and the far top edges (the viewer is on
  // the side of the corner x = 1, y = 0).
  const std::string edge = "#9a9a9a";
  c.polyline({P(0, 0, 0), P(1, 0, 0), P(1, 1, 0), P(0, 1, 0), P(0, 0, 0)}, edge, 0.7, false);
  for (const auto& [X, Y] : {std::pair{0.0, 0.0}, {0.0, 1.0}, {1.0, 1.0}})
    c.polyline({P(X, Y, 0), P(X, Y, 1)}, edge, 0.7, false);
  c.polyline({P(0, 0, 1), P(0, 1, 1), P(1, 1, 1)}, edge, 0.7, false);
  // Floor grid at the x and y ticks, labelled along the near edges; z on the left far edge.
  for (const double t : niceTicks(r[0].lo, r[0].hi, 4)) {
    const double X = norm(0, t);
    c.polyline({P(X, 0, 0), P(X, 1, 0)}, "#e4e4e4", 0.5, false);
    const Pt a = P(X, 0, 0);
    if (X < 0.92) c.text(a.x - 2, a.y + 10, formatNumber(t, 4), 7, 0);  // clear of the y labels
  }
  for (const double t : niceTicks(r[1].lo, r[1].hi, 4)) {
    const double Y = norm(1, t);
    c.polyline({P(0, Y, 0), P(1, Y, 0)}, "#e4e4e4", 0.5, false);
    const Pt a = P(1, Y, 0);
    c.text(a.x + 4, a.y + 7, formatNumber(t, 4), 7, -1);
  }
  for (const double t : niceTicks(r[2].lo, r[2].hi, 4)) {
    const double Z = norm(2, t);
    const Pt a = P(0, 0, Z);
    c.polyline({P(0, 1, Z), a}, "#ececec", 0.5, false);
    c.text(a.x - 3, a.y + 2.5, formatNumber(t, 4), 7, 1);
  }
  {
    const Pt ax = P(0.5, 0, 0), ay = P(1, 0.5, 0), az_ = P(0, 0, 1);
    c.text(ax.x - 10, ax.y + 22, p.x_label.empty() ? "x" : p.x_label, 8, 0);
    c.text(ay.x + 22, ay.y + 18, p.y_label.empty() ? "y" : p.y_label, 8, 0);
    c.text(az_.x, az_.y - 6, p.z_label.empty() ? "z" : p.z_label, 8, 0);
  }
  // The curves, each with its shadow on the floor; drawn last to first (the flown one on top).
  for (int pass = 0; pass < 2; ++pass) {
    for (auto it = p.series.rbegin(); it != p.series.rend(); ++it) {
      const Series& ser = *it;
      const std::size_t n = std::min({ser.x.size(), ser.y.size(), ser.z.size()});
      const std::size_t step = std::max<std::size_t>(1, n / 1500);
      std::vector<Pt> pts;
      std::vector<bool> ok;
      for (std::size_t i = 0; i < n; i += step) {
        const bool finite =
            std::isfinite(ser.x[i]) && std::isfinite(ser.y[i]) && std::isfinite(ser.z[i]);
        const double Z = pass == 0 ? 0.0 : (finite ? norm(2, ser.z[i]) : 0.0);
        pts.push_back(finite ? P(norm(0, ser.x[i]), norm(1, ser.y[i]), Z) : Pt{0, 0});
        ok.push_back(finite);
      }
      if (pass == 0) {
        std::vector<Pt> run;
        for (std::size_t i = 0; i < pts.size(); ++i) {
          if (ok[i]) run.push_back(pts[i]);
          if ((!ok[i] || i + 1 == pts.size()) && run.size() > 1) {
            c.polyline(run, "#d0d0d0", 0.8, ser.dashed);
            run.clear();
          }
        }
      } else {
        drawCurve(c, pts, ok, ser);
      }
    }
  }
  drawLegend(c, p, x0 + w - 2, y0 + (p.title.empty() ? 2 : 14));
}

void drawPlot(Canvas& c, const Plot& p, double x0, double y0, double w, double h) {
  if (p.kind == PlotKind::kIsometric)
    drawIsometric(c, p, x0, y0, w, h);
  else
    drawLines(c, p, x0, y0, w, h);
}

// ---------------------------------------------------------------------------------------------
// HTML and SVG
// ---------------------------------------------------------------------------------------------

std::string escapeXml(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        // Control characters other than tab and newline are not allowed in XML.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\n' && c != '\t')
          out += ' ';
        else
          out += c;
    }
  }
  return out;
}

class SvgCanvas : public Canvas {
 public:
  std::string body;
  void polyline(const std::vector<Pt>& pts, const std::string& colour, double width,
                bool dashed) override {
    if (pts.size() < 2) return;
    body += "<polyline fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"" +
            formatNumber(width, 3) + "\"";
    if (dashed) body += " stroke-dasharray=\"4 3\"";
    body += " points=\"";
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (i) body += ' ';
      body += fixed1(pts[i].x);
      body += ',';
      body += fixed1(pts[i].y);
    }
    body += "\"/>\n";
  }
  void rect(double x, double y, double w, double h, const std::string& stroke,
            const std::string& fill) override {
    body += "<rect x=\"" + fixed1(x) + "\" y=\"" + fixed1(y) + "\" width=\"" + fixed1(w) +
            "\" height=\"" + fixed1(h) + "\" fill=\"" + (fill.empty() ? "none" : fill) +
            "\" stroke=\"" + (stroke.empty() ? "none" : stroke) + "\" stroke-width=\"0.8\"/>\n";
  }
  void text(double x, double y, const std::string& utf8, double size, int anchor, bool vertical,
            const std::string& colour, Font font) override {
    body += "<text x=\"" + fixed1(x) + "\" y=\"" + fixed1(y) + "\" font-size=\"" +
            formatNumber(size, 3) + "\"";
    if (anchor == 0) body += " text-anchor=\"middle\"";
    if (anchor > 0) body += " text-anchor=\"end\"";
    if (vertical) body += " transform=\"rotate(-90 " + fixed1(x) + " " + fixed1(y) + ")\"";
    if (colour != "#222222") body += " fill=\"" + colour + "\"";
    if (font == Font::kBold) body += " font-weight=\"bold\"";
    body += ">" + escapeXml(utf8) + "</text>\n";
  }
};

bool isNumberCell(const std::string& s) {
  if (s.empty()) return false;
  std::size_t digits = 0;
  for (const char c : s) {
    if (std::isdigit(static_cast<unsigned char>(c))) {
      ++digits;
      continue;
    }
    if (std::string_view("+-.eE %").find(c) == std::string_view::npos &&
        s.find("\xE2\x88\x92") == std::string::npos)  // U+2212
      return false;
  }
  return digits > 0;
}

std::string slug(const std::string& text, int index) {
  std::string s = "s" + std::to_string(index) + "-";
  for (const char c : text) {
    if (std::isalnum(static_cast<unsigned char>(c)))
      s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    else if (!s.empty() && s.back() != '-')
      s += '-';
    if (s.size() > 48) break;
  }
  while (!s.empty() && s.back() == '-')
    s.pop_back();
  return s;
}

}  // namespace

std::string plotToSvg(const Plot& p, double w, double h) {
  SvgCanvas c;
  drawPlot(c, p, 0, 0, w, h);
  return "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + fixed1(w) + "\" height=\"" +
         fixed1(h) + "\" viewBox=\"0 0 " + fixed1(w) + " " + fixed1(h) +
         "\" font-family=\"Helvetica, Arial, sans-serif\" role=\"img\"><title>" +
         escapeXml(p.title) + "</title>\n" + c.body + "</svg>";
}

std::string toHtml(const Document& d) {
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
       escapeXml(d.title) +
       "</title>\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
       "<style>\n"
       "body{font-family:Helvetica,Arial,sans-serif;max-width:1060px;margin:2em auto;"
       "padding:0 1em;color:#222;line-height:1.45}\n"
       "h1{font-size:1.7em;margin-bottom:.2em}h2{margin-top:2em;border-bottom:1px solid #ccc}\n"
       ".subtitle{color:#555;margin-top:0}\n"
       "table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.88em}\n"
       "th,td{border:1px solid #ccc;padding:.25em .55em;vertical-align:top}\n"
       "th{background:#f0f0f0}td.num{text-align:right;font-variant-numeric:tabular-nums}\n"
       "td.pass{color:#17702a;font-weight:bold}td.fail{color:#b3141d;font-weight:bold}\n"
       "caption{caption-side:top;text-align:left;font-weight:bold;padding-bottom:.3em}\n"
       "figure{margin:1.2em 0}figure .panels{display:flex;flex-wrap:wrap;gap:8px}\n"
       "figcaption{font-size:.92em;color:#333;margin-top:.3em}\n"
       "pre{background:#f7f7f7;border:1px solid #ddd;padding:.6em;overflow-x:auto;"
       "font-size:.8em}\n"
       "details{margin:.4em 0}summary{cursor:pointer}\n"
       "nav ol{columns:2}\n"
       "</style>\n</head>\n<body>\n";
  h += "<h1>" + escapeXml(d.title) + "</h1>\n";
  if (!d.subtitle.empty()) h += "<p class=\"subtitle\">" + escapeXml(d.subtitle) + "</p>\n";
  // Table of contents of the level-2 headings.
  std::string toc;
  for (std::size_t i = 0; i < d.blocks.size(); ++i) {
    const Block& b = d.blocks[i];
    if (b.kind == Block::Kind::kHeading && b.level <= 2)
      toc += "<li><a href=\"#" + slug(b.text, static_cast<int>(i)) + "\">" + escapeXml(b.text) +
             "</a></li>\n";
  }
  if (!toc.empty()) h += "<nav><h2>Contents</h2><ol>\n" + toc + "</ol></nav>\n";
  for (std::size_t i = 0; i < d.blocks.size(); ++i) {
    const Block& b = d.blocks[i];
    switch (b.kind) {
      case Block::Kind::kHeading: {
        const std::string tag = "h" + std::to_string(std::min(b.level + 1, 4));
        h += "<" + tag + " id=\"" + slug(b.text, static_cast<int>(i)) + "\">" + escapeXml(b.text) +
             "</" + tag + ">\n";
        break;
      }
      case Block::Kind::kParagraph:
        h += "<p>" + escapeXml(b.text) + "</p>\n";
        break;
      case Block::Kind::kList:
        h += "<ul>\n";
        for (const std::string& item : b.items)
          h += "<li>" + escapeXml(item) + "</li>\n";
        h += "</ul>\n";
        break;
      case Block::Kind::kTable: {
        h += "<table>\n";
        if (!b.table.caption.empty())
          h += "<caption>" + escapeXml(b.table.caption) + "</caption>\n";
        h += "<tr>";
        for (const std::string& c : b.table.header)
          h += "<th>" + escapeXml(c) + "</th>";
        h += "</tr>\n";
        for (const auto& row : b.table.rows) {
          h += "<tr>";
          for (const std::string& c : row) {
            const char* cls = c == "PASS"       ? " class=\"pass\""
                              : c == "FAIL"     ? " class=\"fail\""
                              : isNumberCell(c) ? " class=\"num\""
                                                : "";
            h += std::string("<td") + cls + ">" + escapeXml(c) + "</td>";
          }
          h += "</tr>\n";
        }
        h += "</table>\n";
        break;
      }
      case Block::Kind::kFigure: {
        const std::size_t n = b.figure.panels.size();
        h += "<figure>\n<div class=\"panels\">\n";
        for (const Plot& p : b.figure.panels) {
          const bool iso = p.kind == PlotKind::kIsometric;
          const double w = n >= 2 ? 516 : (iso ? 620 : 720);
          const double hh = iso ? 380 : (n >= 2 ? 250 : 280);
          h += plotToSvg(p, w, hh) + "\n";
        }
        h += "</div>\n<figcaption>" + escapeXml(b.figure.caption) + "</figcaption>\n</figure>\n";
        break;
      }
      case Block::Kind::kCode:
        h += "<details><summary>" + escapeXml(b.summary) + "</summary>\n<pre>" + escapeXml(b.text) +
             "</pre></details>\n";
        break;
    }
  }
  h += "</body>\n</html>\n";
  return h;
}

// ---------------------------------------------------------------------------------------------
// PDF
// ---------------------------------------------------------------------------------------------

namespace {

constexpr double kPageW = 595.276, kPageH = 841.89;  // A4 [pt]
constexpr double kMargin = 54;
constexpr double kTextW = kPageW - 2 * kMargin;

std::string pdfEscape(const std::string& ansi) {
  std::string out;
  for (const char c : ansi) {
    if (c == '(' || c == ')' || c == '\\') out += '\\';
    if (c == '\n') continue;
    out += c;
  }
  return out;
}

std::string rgb(const std::string& hex) {
  auto nib = [](char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return 0;
  };
  double v[3] = {0, 0, 0};
  if (hex.size() == 7)
    for (int i = 0; i < 3; ++i)
      v[i] = (nib(hex[1 + 2 * i]) * 16 + nib(hex[2 + 2 * i])) / 255.0;
  return fixed3(v[0]) + " " + fixed3(v[1]) + " " + fixed3(v[2]);
}

const char* fontName(Font f) {
  switch (f) {
    case Font::kBold:
      return "/F2";
    case Font::kItalic:
      return "/F4";
    case Font::kMono:
      return "/F3";
    default:
      return "/F1";
  }
}

/// Draws in page coordinates with the origin at the top left, y down (like the SVG).
class PdfCanvas : public Canvas {
 public:
  explicit PdfCanvas(std::string& stream) : s_(stream) {}
  double X(double x) const { return x; }
  double Y(double y) const { return kPageH - y; }
  void polyline(const std::vector<Pt>& pts, const std::string& colour, double width,
                bool dashed) override {
    if (pts.size() < 2) return;
    s_ += rgb(colour) + " RG " + formatNumber(width, 3) + " w " +
          (dashed ? "[3 2] 0 d" : "[] 0 d") + "\n";
    for (std::size_t i = 0; i < pts.size(); ++i) {
      s_ += fixed1(X(pts[i].x)) + " " + fixed1(Y(pts[i].y)) + (i == 0 ? " m\n" : " l\n");
    }
    s_ += "S\n";
  }
  void rect(double x, double y, double w, double h, const std::string& stroke,
            const std::string& fill) override {
    const std::string r =
        fixed1(X(x)) + " " + fixed1(Y(y + h)) + " " + fixed1(w) + " " + fixed1(h) + " re ";
    if (!fill.empty()) s_ += rgb(fill) + " rg " + r + "f\n";
    if (!stroke.empty()) s_ += rgb(stroke) + " RG 0.6 w [] 0 d " + r + "S\n";
  }
  void text(double x, double y, const std::string& utf8, double size, int anchor, bool vertical,
            const std::string& colour, Font font) override {
    rawText(x, y, toWinAnsi(utf8), size, anchor, vertical, colour, font);
  }
  void rawText(double x, double y, const std::string& ansi, double size, int anchor, bool vertical,
               const std::string& colour, Font font) {
    const double w = textWidth(ansi, size, font);
    const double shift = anchor < 0 ? 0 : (anchor == 0 ? w / 2 : w);
    s_ += "BT " + std::string(fontName(font)) + " " + formatNumber(size, 4) + " Tf " + rgb(colour) +
          " rg ";
    if (vertical)
      s_ += "0 1 -1 0 " + fixed1(X(x)) + " " + fixed1(Y(y) - shift) + " Tm";
    else
      s_ += "1 0 0 1 " + fixed1(X(x) - shift) + " " + fixed1(Y(y)) + " Tm";
    s_ += " (" + pdfEscape(ansi) + ") Tj ET\n";
  }

 private:
  std::string& s_;
};

class PdfLayout {
 public:
  explicit PdfLayout(std::string title) : title_(std::move(title)) { newPage(); }

  std::vector<std::string> finish() {
    footer();
    return pages_;
  }

  void titleBlock(const std::string& title, const std::string& subtitle) {
    y_ += 20;
    for (const std::string& l : wrap(toWinAnsi(title), kTextW, 20, Font::kBold)) {
      canvas().rawText(kMargin, y_, l, 20, -1, false, "#111111", Font::kBold);
      y_ += 25;
    }
    if (!subtitle.empty()) {
      for (const std::string& l : wrap(toWinAnsi(subtitle), kTextW, 9.5, Font::kRegular)) {
        canvas().rawText(kMargin, y_, l, 9.5, -1, false, "#555555", Font::kRegular);
        y_ += 12.5;
      }
    }
    y_ += 10;
  }

  void heading(int level, const std::string& text) {
    const double size = level == 1 ? 16 : (level == 2 ? 12.5 : 10.5);
    const std::vector<std::string> lines = wrap(toWinAnsi(text), kTextW, size, Font::kBold);
    const double h = static_cast<double>(lines.size()) * size * 1.25;
    if (level == 1 && y_ > kMargin + 40) newPage();
    ensure(h + size + 60);  // keep a heading with what follows it
    y_ += level == 1 ? 6 : size * 0.9;
    for (const std::string& l : lines) {
      y_ += size;
      canvas().rawText(kMargin, y_, l, size, -1, false, "#111111", Font::kBold);
      y_ += size * 0.25;
    }
    if (level == 1) {
      canvas().polyline({{kMargin, y_ + 3}, {kMargin + kTextW, y_ + 3}}, "#999999", 0.6, false);
      y_ += 6;
    }
    y_ += 5;
  }

  void paragraph(const std::string& text, double indent = 0, const std::string& bullet = "") {
    const double size = 9.3, lead = 12.2;
    const std::vector<std::string> lines =
        wrap(toWinAnsi(text), kTextW - indent, size, Font::kRegular);
    for (std::size_t i = 0; i < lines.size(); ++i) {
      ensure(lead);
      y_ += size;
      if (i == 0 && !bullet.empty())
        canvas().rawText(kMargin + indent - 9, y_, bullet, size, -1, false, "#222222",
                         Font::kRegular);
      canvas().rawText(kMargin + indent, y_, lines[i], size, -1, false, "#222222", Font::kRegular);
      y_ += lead - size;
    }
    y_ += 5;
  }

  void list(const std::vector<std::string>& items) {
    for (const std::string& item : items) {
      paragraph(item, 14, "\x95");
      y_ -= 3;
    }
    y_ += 3;
  }

  void table(const Table& t) {
    const std::size_t cols = t.header.size();
    if (cols == 0) return;
    double size = 7.6;
    std::vector<std::vector<std::string>> cells;
    cells.push_back({});
    for (const std::string& c : t.header)
      cells.back().push_back(toWinAnsi(c));
    for (const auto& row : t.rows) {
      cells.push_back({});
      for (std::size_t j = 0; j < cols; ++j)
        cells.back().push_back(j < row.size() ? toWinAnsi(row[j]) : std::string());
    }
    // Column widths: natural widths; too wide, the wide columns share what is left (wrapped),
    // never narrower than their longest word; still too wide, the font shrinks.
    std::vector<double> width(cols, 0.0), word(cols, 0.0);
    auto measure = [&](double sz) {
      for (std::size_t j = 0; j < cols; ++j) {
        width[j] = word[j] = 0;
        for (std::size_t i = 0; i < cells.size(); ++i) {
          const Font f = i == 0 ? Font::kBold : Font::kRegular;
          width[j] = std::max(width[j], textWidth(cells[i][j], sz, f) + 7);
          std::size_t p = 0;
          const std::string& s = cells[i][j];
          while (p <= s.size()) {
            const std::size_t q = std::min(s.find(' ', p), s.size());
            word[j] = std::max(word[j], textWidth(s.substr(p, q - p), sz, f) + 7);
            p = q + 1;
          }
        }
      }
    };
    for (int attempt = 0; attempt < 8; ++attempt) {
      measure(size);
      double total = 0;
      for (const double w : width)
        total += w;
      if (total <= kTextW) break;
      // Shrink the widest columns towards their longest word.
      const double fair = kTextW / static_cast<double>(cols);
      double fixed = 0, flexible = 0;
      for (std::size_t j = 0; j < cols; ++j)
        (width[j] <= fair ? fixed : flexible) += width[j];
      const double room = kTextW - fixed;
      bool fits = room > 0;
      for (std::size_t j = 0; j < cols && fits; ++j)
        if (width[j] > fair) {
          width[j] = std::max(word[j], width[j] * room / flexible);
        }
      total = 0;
      for (const double w : width)
        total += w;
      if (fits && total <= kTextW + 0.5) break;
      size *= 0.9;
    }
    const double lead = size * 1.3;
    auto rowHeight = [&](std::size_t i) {
      std::size_t lines = 1;
      for (std::size_t j = 0; j < cols; ++j)
        lines = std::max(
            lines,
            wrap(cells[i][j], width[j] - 6, size, i == 0 ? Font::kBold : Font::kRegular).size());
      return static_cast<double>(lines) * lead + 3;
    };
    auto drawRow = [&](std::size_t i) {
      const double h = rowHeight(i);
      double x = kMargin;
      if (i == 0) canvas().rect(kMargin, y_, sum(width), h, "", "#eeeeee");
      for (std::size_t j = 0; j < cols; ++j) {
        const Font f = i == 0 ? Font::kBold : Font::kRegular;
        const std::string& cell = cells[i][j];
        const std::string colour = cell == "PASS"   ? "#17702a"
                                   : cell == "FAIL" ? "#b3141d"
                                                    : "#222222";
        const bool num = i > 0 && isNumberCell(cell);
        double yy = y_ + size + 1;
        for (const std::string& l : wrap(cell, width[j] - 6, size, f)) {
          if (num)
            canvas().rawText(x + width[j] - 3.5, yy, l, size, 1, false, colour, f);
          else
            canvas().rawText(x + 3.5, yy, l, size, -1, false, colour,
                             cell == "PASS" || cell == "FAIL" ? Font::kBold : f);
          yy += lead;
        }
        x += width[j];
      }
      canvas().polyline({{kMargin, y_ + h}, {kMargin + sum(width), y_ + h}}, "#cccccc", 0.4, false);
      y_ += h;
    };
    if (!t.caption.empty()) {
      ensure(40);
      for (const std::string& l : wrap(toWinAnsi(t.caption), kTextW, 8.8, Font::kBold)) {
        y_ += 8.8;
        canvas().rawText(kMargin, y_, l, 8.8, -1, false, "#222222", Font::kBold);
        y_ += 2.5;
      }
      y_ += 3;
    }
    ensure(rowHeight(0) + (cells.size() > 1 ? rowHeight(1) : 0));
    canvas().polyline({{kMargin, y_}, {kMargin + sum(width), y_}}, "#999999", 0.6, false);
    drawRow(0);
    for (std::size_t i = 1; i < cells.size(); ++i) {
      if (y_ + rowHeight(i) > kPageH - kMargin) {
        newPage();
        canvas().polyline({{kMargin, y_}, {kMargin + sum(width), y_}}, "#999999", 0.6, false);
        drawRow(0);  // the header again on the new page
      }
      drawRow(i);
    }
    y_ += 10;
  }

  void figure(const Figure& f) {
    const std::size_t n = std::max<std::size_t>(1, f.panels.size());
    bool iso = false;
    for (const Plot& p : f.panels)
      iso = iso || p.kind == PlotKind::kIsometric;
    const double h = iso ? 250 : (n >= 2 ? 175 : 200);
    const double panel_w = n >= 2 ? kTextW / static_cast<double>(n) : kTextW * (iso ? 0.75 : 0.8);
    const std::vector<std::string> cap = wrap(toWinAnsi(f.caption), kTextW, 8.5, Font::kItalic);
    ensure(h + static_cast<double>(cap.size()) * 11 + 8);
    double x = n >= 2 ? kMargin : kMargin + 0.5 * (kTextW - panel_w);
    for (const Plot& p : f.panels) {
      PdfCanvas c = canvas();
      drawPlot(c, p, x, y_, panel_w, h);
      x += panel_w;
    }
    y_ += h + 2;
    for (const std::string& l : cap) {
      y_ += 8.5;
      canvas().rawText(kMargin, y_, l, 8.5, -1, false, "#333333", Font::kItalic);
      y_ += 2.5;
    }
    y_ += 10;
  }

  /// Verbatim text in three balanced columns of Courier (a scenario's JSON is narrow and long).
  void code(const std::string& summary, const std::string& text) {
    const double size = 5.8, lead = 6.8, gap = 12;
    const double col_w = (kTextW - 2 * gap) / 3;
    ensure(30);
    y_ += 8.5;
    for (const std::string& l : wrap(toWinAnsi(summary), kTextW, 8.5, Font::kBold)) {
      canvas().rawText(kMargin, y_, l, 8.5, -1, false, "#222222", Font::kBold);
      y_ += 10.5;
    }
    y_ -= 4;
    const auto per_line = static_cast<std::size_t>(col_w / (0.6 * size));
    std::vector<std::string> lines;
    const std::string ansi = toWinAnsi(text);
    std::size_t start = 0;
    while (start < ansi.size()) {
      const std::size_t nl = std::min(ansi.find('\n', start), ansi.size());
      std::string line = ansi.substr(start, nl - start);
      do {
        lines.push_back(line.substr(0, per_line));
        line = line.size() > per_line ? "    " + line.substr(per_line) : std::string();
      } while (!line.empty());
      start = nl + 1;
    }
    std::size_t next = 0;
    while (next < lines.size()) {
      const auto rows_free = static_cast<std::size_t>((kPageH - kMargin - y_) / lead);
      if (rows_free < 4) {
        newPage();
        continue;
      }
      const std::size_t left = lines.size() - next;
      const std::size_t rows = std::min(rows_free, (left + 2) / 3);
      for (int col = 0; col < 3; ++col)
        for (std::size_t r = 0; r < rows && next < lines.size(); ++r, ++next)
          canvas().rawText(kMargin + col * (col_w + gap), y_ + static_cast<double>(r + 1) * lead,
                           lines[next], size, -1, false, "#333333", Font::kMono);
      y_ += static_cast<double>(rows) * lead;
      if (next < lines.size()) newPage();
    }
    y_ += 8;
  }

 private:
  static double sum(const std::vector<double>& v) {
    double s = 0;
    for (const double x : v)
      s += x;
    return s;
  }
  PdfCanvas canvas() { return PdfCanvas(pages_.back()); }
  void ensure(double h) {
    if (y_ + h > kPageH - kMargin && y_ > kMargin + 1) newPage();
  }
  void footer() {
    if (pages_.empty()) return;
    const std::string label = toWinAnsi(title_) + "  \x97  page " + std::to_string(pages_.size());
    canvas().rawText(kPageW / 2, kPageH - 28, label, 7.5, 0, false, "#777777", Font::kRegular);
  }
  void newPage() {
    footer();
    pages_.emplace_back();
    y_ = kMargin;
  }

  std::string title_;
  std::vector<std::string> pages_;
  double y_ = kMargin;
};

}  // namespace

std::string toPdf(const Document& d) {
  PdfLayout layout(d.title);
  layout.titleBlock(d.title, d.subtitle);
  for (const Block& b : d.blocks) {
    switch (b.kind) {
      case Block::Kind::kHeading:
        layout.heading(b.level, b.text);
        break;
      case Block::Kind::kParagraph:
        layout.paragraph(b.text);
        break;
      case Block::Kind::kList:
        layout.list(b.items);
        break;
      case Block::Kind::kTable:
        layout.table(b.table);
        break;
      case Block::Kind::kFigure:
        layout.figure(b.figure);
        break;
      case Block::Kind::kCode:
        layout.code(b.summary, b.text);
        break;
    }
  }
  const std::vector<std::string> pages = layout.finish();

  // Objects: 1 catalog, 2 page tree, 3-6 fonts, 7 info, then a page and its content per page.
  std::string pdf = "%PDF-1.4\n%\xE2\xE3\xCF\xD3\n";
  std::vector<std::size_t> offsets;
  auto object = [&](const std::string& body) {
    offsets.push_back(pdf.size());
    pdf += std::to_string(offsets.size()) + " 0 obj\n" + body + "\nendobj\n";
  };
  const int first_page = 8;
  std::string kids;
  for (std::size_t i = 0; i < pages.size(); ++i)
    kids += (i ? " " : "") + std::to_string(first_page + 2 * static_cast<int>(i)) + " 0 R";
  object("<< /Type /Catalog /Pages 2 0 R >>");
  object("<< /Type /Pages /Kids [" + kids + "] /Count " + std::to_string(pages.size()) + " >>");
  for (const char* base : {"Helvetica", "Helvetica-Bold", "Courier", "Helvetica-Oblique"})
    object(std::string("<< /Type /Font /Subtype /Type1 /BaseFont /") + base +
           " /Encoding /WinAnsiEncoding >>");
  object("<< /Title (" + pdfEscape(toWinAnsi(d.title)) + ") /Producer (QuadTrack) >>");
  for (std::size_t i = 0; i < pages.size(); ++i) {
    const int content = first_page + 2 * static_cast<int>(i) + 1;
    object("<< /Type /Page /Parent 2 0 R /MediaBox [0 0 " + fixed3(kPageW) + " " + fixed3(kPageH) +
           "] /Resources << /Font << /F1 3 0 R /F2 4 0 R /F3 5 0 R /F4 6 0 R >> >> /Contents " +
           std::to_string(content) + " 0 R >>");
    object("<< /Length " + std::to_string(pages[i].size()) + " >>\nstream\n" + pages[i] +
           "endstream");
  }
  const std::size_t xref = pdf.size();
  pdf += "xref\n0 " + std::to_string(offsets.size() + 1) + "\n0000000000 65535 f \n";
  for (const std::size_t off : offsets) {
    std::string num = std::to_string(off);
    pdf += std::string(10 - std::min<std::size_t>(10, num.size()), '0') + num + " 00000 n \n";
  }
  pdf += "trailer\n<< /Size " + std::to_string(offsets.size() + 1) +
         " /Root 1 0 R /Info 7 0 R >>\nstartxref\n" + std::to_string(xref) + "\n%%EOF\n";
  return pdf;
}

}  // namespace quadtrack::doc
