#include "quadtrack/shortest_double.h"

#include <array>
#include <atomic>
#include <bit>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
// The batch's decimals in 8-lane AVX-512 code where the CPU has it (chosen at run time).
#if defined(__x86_64__) && defined(__GNUC__)
#define QUADTRACK_SHORTEST_AVX512 1
// GCC 12's AVX-512 intrinsics start their results from _mm512_undefined_epi32(), which its
// -Wuninitialized reports at -O3 (GCC bug 105593).
#if defined(__clang__)
#include <immintrin.h>
#else
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#endif
#else
#define QUADTRACK_SHORTEST_AVX512 0
#endif

#include "pow10_table.h"

namespace quadtrack {
namespace {

static_assert(alignof(unsigned __int128) >= 16, "the point masks are loaded as SSE2 words");
static_assert(std::endian::native == std::endian::little,
              "the digit words are laid out for little-endian memory");

using u64 = std::uint64_t;
using u128 = unsigned __int128;

// IEEE 754 binary64: value = c 2^q with c < 2^53 (C_MIN = 2^52 for normal values).
constexpr int kP = 53;        // precision (bits of c)
constexpr int kQMin = -1074;  // q of the subnormals
constexpr u64 kCMin = u64{1} << 52;
constexpr u64 kMask63 = (u64{1} << 63) - 1;

// floor(log10(2^e)), floor(log10(3/4 2^e)) and floor(log2(10^e)) by fixed-point products, exact
// for |e| <= 1100 and 330 (checked against exact rationals when tools/gen_pow10_table.py was
// written; Giulietti's section 9.4 states wider ranges).
constexpr int floorLog10Pow2(int e) {
  return static_cast<int>((static_cast<std::int64_t>(e) * 661'971'961'083) >> 41);
}
constexpr int floorLog10ThreeQuartersPow2(int e) {
  return static_cast<int>((static_cast<std::int64_t>(e) * 661'971'961'083 - 274'743'187'321) >> 41);
}
constexpr int floorLog2Pow10(int e) {
  return static_cast<int>((static_cast<std::int64_t>(e) * 913'124'641'741) >> 38);
}

constexpr u64 mulHigh(u64 a, u64 b) {
  return static_cast<u64>((static_cast<u128>(a) * b) >> 64);
}

/// The round-to-odd product g cp / 2^127 of section 9.8 (g = g1 2^63 + g0): the integer part,
/// with its lowest bit set when a fraction was dropped.
inline u64 roundToOdd(u64 g1, u64 g0, u64 cp) {
  const u64 x1 = mulHigh(g0, cp);
  const u128 y = static_cast<u128>(g1) * cp;
  const u64 y0 = static_cast<u64>(y), y1 = static_cast<u64>(y >> 64);
  const u64 z = (y0 >> 1) + x1;
  const u64 vbp = y1 + (z >> 63);
  return vbp | (((z & kMask63) + kMask63) >> 63);
}

/// The decimal f 10^e (f may end in zeros).
struct Decimal {
  u64 f;
  int e;
};

/// The shortest decimal in the rounding interval of v = c 2^q, the closest to v among those
/// (the even one on a tie): Giulietti's figure 7 with the computations of his figure 9.
[[gnu::always_inline]] inline Decimal toDecimal(int q, u64 c) {
  const u64 out = c & 1;  // the interval's bounds round to v when c is even
  const u64 cb = c << 2;
  const u64 cbr = cb + 2;
  u64 cbl;
  int k;
  if (c != kCMin || q == kQMin) {  // regular spacing
    cbl = cb - 2;
    k = floorLog10Pow2(q);
  } else {  // at a power of two the spacing below is half the spacing above
    cbl = cb - 1;
    k = floorLog10ThreeQuartersPow2(q);
  }
  const int h = q + floorLog2Pow10(-k) + 2;
  const int i = 2 * (k - detail::kPow10KMin);
  const u64 g1 = detail::kPow10G[i], g0 = detail::kPow10G[i + 1];
  const u64 vb = roundToOdd(g1, g0, cb << h);
  const u64 vbl = roundToOdd(g1, g0, cbl << h);
  const u64 vbr = roundToOdd(g1, g0, cbr << h);
  const u64 s = vb >> 2;
  // The candidates are compared without branches: which of them lies in the interval is as
  // good as random from one value to the next, and a mispredicted branch costs more than
  // computing them all.
  // One digit fewer: u' = 10 floor(s / 10) and w' = u' + 10 (section 9.3). Giulietti tries
  // them from s >= 100 on because Java's Double.toString wants two digits; the shortest form
  // wants them from s >= 10 on (the smallest subnormals: 8e-323, not 7.9e-323). Normal values
  // have s >= 10^15. Below 10, s and t are one digit each.
  const u64 s10 = s / 10;
  const u64 sp10 = 10 * s10;
  const u64 tp10 = sp10 + 10;
  const bool upin = vbl + out <= sp10 << 2;
  const bool wpin = (tp10 << 2) + out <= vbr;
  const bool shorter = (s >= 10) & (upin != wpin);
  const u64 fewer10 = s10 + (upin ? 0 : 1);  // u' / 10 or w' / 10
  // u = s 10^k and w = t 10^k: the one in the interval, or the closer of the two (the even one
  // on a tie).
  const u64 t = s + 1;
  const bool uin = vbl + out <= s << 2;
  const bool win = (t << 2) + out <= vbr;
  const std::int64_t cmp = static_cast<std::int64_t>(vb - ((s + t) << 1));
  const bool take_s = uin != win ? uin : (cmp < 0) | ((cmp == 0) & ((s & 1) == 0));
  // The one-digit-fewer candidate comes back as f / 10 with e + 1: its zero is known, so the
  // caller's trailing-zero loop does not pay a mispredicted branch for it (half the values).
  return shorter ? Decimal{fewer10, k + 1} : Decimal{take_s ? s : t, k};
}

constexpr u64 kPow10[20] = {1,
                            10,
                            100,
                            1000,
                            10000,
                            100000,
                            1000000,
                            10000000,
                            100000000,
                            1000000000,
                            10000000000,
                            100000000000,
                            1000000000000,
                            10000000000000,
                            100000000000000,
                            1000000000000000,
                            10000000000000000,
                            100000000000000000,
                            1000000000000000000,
                            10000000000000000000u};

/// The number of decimal digits of f > 0: from its bit length (log10(2) ~ 1233 / 4096), then
/// one comparison.
inline int digitCount(u64 f) {
  const int bits = 64 - __builtin_clzll(f);
  const int guess = (bits * 1233) >> 12;  // floor(log10(2^bits)), one too small at most
  return guess + (f >= kPow10[guess] ? 1 : 0);
}

/// For a point after byte b (0..15) of a 16-byte word: the bytes before it, the point itself,
/// and the bytes after it (once they are moved up one place).
struct PointMasks {
  u128 below[16], dot[16], above[16];
};
constexpr PointMasks makePointMasks() {
  PointMasks m{};
  for (int b = 0; b < 16; ++b)
    for (int i = 0; i < 16; ++i) {
      const u128 byte = static_cast<u128>(0xff) << (8 * i);
      if (i < b) m.below[b] |= byte;
      if (i == b) m.dot[b] = static_cast<u128>('.') << (8 * i);
      if (i > b) m.above[b] |= byte;
    }
  return m;
}
inline constexpr PointMasks kPointMasks = makePointMasks();

inline void store8(char* p, u64 w) {
  std::memcpy(p, &w, 8);
}

/// Sixteen ASCII digits in one register, the first in the lowest byte (the order of memory on
/// this little-endian target), in 64-bit words and lane arithmetic within them (SWAR): any
/// target.
struct SwarDigits {
  u128 w;

  /// The sixteen digits of x < 10^16, leading zeros included.
  static SwarDigits of(u64 x) { return of(x / 100000000, x % 100000000); }
  /// The digits of hi 10^8 + lo (both < 10^8).
  static SwarDigits of(u64 hi, u64 lo) {
    return {eight(static_cast<std::uint32_t>(hi)) |
            (static_cast<u128>(eight(static_cast<std::uint32_t>(lo))) << 64)};
  }
  /// x < 10^8 splits into two 4-digit halves (32-bit lanes), each into two 2-digit quarters
  /// (16-bit lanes), each into two digits (bytes); no lane overflows into the next
  /// (10^4 * 10486 < 2^32, 100 * 103 < 2^16), and q * 10486 >> 20 = q / 100 for q < 10^4,
  /// q * 103 >> 10 = q / 10 for q < 100.
  static u64 eight(std::uint32_t x) {
    const u64 halves = (x / 10000) | (u64{x % 10000} << 32);
    const u64 hundreds = ((halves * 10486) >> 20) & 0x0000007F0000007Full;
    const u64 quarters = hundreds | ((halves - hundreds * 100) << 16);
    const u64 tens = ((quarters * 103) >> 10) & 0x000F000F000F000Full;
    const u64 digits = tens | ((quarters - tens * 10) << 8);
    return digits + 0x3030303030303030ull;
  }
  /// Bit i is set when digit i is not '0'.
  unsigned nonzero() const {
    unsigned m = 0;
    for (int i = 0; i < 16; ++i)
      m |= (static_cast<unsigned>(w >> (8 * i)) & 0xff) != '0' ? 1u << i : 0u;
    return m;
  }
  /// The digits with a point after digit b: the ones after it move up one place (digit 15
  /// moves out, last() keeps it). Masks from tables instead of 128-bit shifts by a variable count.
  SwarDigits withPoint(int b) const {
    return {(w & kPointMasks.below[b]) | kPointMasks.dot[b] | ((w << 8) & kPointMasks.above[b])};
  }
  char last() const { return static_cast<char>(w >> 120); }
  void store(char* p) const { std::memcpy(p, &w, 16); }
};

#if defined(__SSE2__)
/// The same sixteen digits in an SSE2 register (x86-64's baseline): one lane operation does
/// for both 8-digit halves what SwarDigits does for each, and the zero digits are one compare
/// and one movemask. On a run's values this and the fast decimal below took a cell from
/// 27.2 to 13.2 ns (24 December 2026).
struct SseDigits {
  __m128i w;

  static SseDigits of(u64 x) { return of(x / 100000000, x % 100000000); }
  static SseDigits of(u64 hi, u64 lo) {
    // Two 8-digit halves in the 64-bit lanes; each splits into 4-digit halves in 32-bit lanes
    // (x * 109951163 >> 40 = x / 10^4 for x < 10^8), those into 2-digit quarters in 16-bit
    // lanes (q * 41944 >> 22 = q / 100 for q < 10^4), those into digits in bytes
    // (q * 6554 >> 16 = q / 10 for q < 100); tests/test_shortest_double.cpp checks every
    // 8-digit half.
    const __m128i v = _mm_set_epi64x(static_cast<long long>(lo), static_cast<long long>(hi));
    const __m128i q4 = _mm_srli_epi64(_mm_mul_epu32(v, _mm_set1_epi64x(109951163)), 40);
    const __m128i r4 = _mm_sub_epi64(v, _mm_mul_epu32(q4, _mm_set1_epi64x(10000)));
    const __m128i y = _mm_or_si128(q4, _mm_slli_epi64(r4, 32));
    const __m128i q2 = _mm_srli_epi16(_mm_mulhi_epu16(y, _mm_set1_epi32(41944)), 6);
    const __m128i r2 = _mm_sub_epi16(y, _mm_mullo_epi16(q2, _mm_set1_epi32(100)));
    const __m128i z = _mm_or_si128(q2, _mm_slli_epi32(r2, 16));
    const __m128i q1 = _mm_mulhi_epu16(z, _mm_set1_epi16(6554));
    const __m128i r1 = _mm_sub_epi16(z, _mm_mullo_epi16(q1, _mm_set1_epi16(10)));
    return {_mm_or_si128(_mm_or_si128(q1, _mm_slli_epi16(r1, 8)), _mm_set1_epi8('0'))};
  }
  unsigned nonzero() const {
    return ~static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(w, _mm_set1_epi8('0')))) &
           0xffffu;
  }
  /// The digits with a point after digit b, by the same masks as SwarDigits (16-byte aligned
  /// u128s, loaded as they are).
  SseDigits withPoint(int b) const {
    const auto load = [](const u128& m) {
      return _mm_load_si128(reinterpret_cast<const __m128i*>(&m));
    };
    return {_mm_or_si128(
        _mm_or_si128(_mm_and_si128(w, load(kPointMasks.below[b])), load(kPointMasks.dot[b])),
        _mm_and_si128(_mm_slli_si128(w, 1), load(kPointMasks.above[b])))};
  }
  char last() const { return static_cast<char>(_mm_extract_epi16(w, 7) >> 8); }
  void store(char* p) const { _mm_storeu_si128(reinterpret_cast<__m128i*>(p), w); }
};
using Digits = SseDigits;
#else
using Digits = SwarDigits;
#endif

/// The characters of first, next (the 17 digits of the value, leading digit first) with n
/// significant digits and e the exponent of the last of them, in std::to_chars's plain format:
/// fixed notation when it is not longer than scientific. Up to 23 bytes at p may be written,
/// the characters beyond the returned end are scratch.
template <class D>
[[gnu::always_inline]] inline char* place(char* p, char first, D next, int e, int n) {
  // Fixed is chosen when it is not longer than scientific (n + (n > 1) + 4 characters, one more
  // for a 3-digit exponent), case by case: a point inside the digits always is; "0.000125"
  // with at most 2 + (n > 1) zeros after the point; the digits, then at most 4 + (n > 1) zeros.
  // (A 3-digit exponent needs 99 zeros or more: scientific either way.)
  const int many = n > 1 ? 1 : 0;
  if (e < 0) {
    if (n + e > 0) {  // a point inside the digits ("12.5"), after n + e of them
      p[0] = first;
      next.withPoint(n + e - 1).store(p + 1);
      p[17] = next.last();  // the 17th digit, pushed out by the point
      return p + n + 1;
    }
    const int zeros = -(n + e);
    if (zeros <= 2 + many) {             // "0.000125"
      store8(p, 0x3030303030302e30ull);  // "0.000000"
      p[2 + zeros] = first;
      next.store(p + 3 + zeros);
      return p + 2 - e;
    }
  } else if (e <= 4 + many) {  // the digits, then zeros ("1200"; at most 17 characters here)
    p[0] = first;
    next.store(p + 1);
    return p + n + e;
  }
  // Scientific: "1.25e-05", "3e+100".
  const int sci_exp = e + n - 1;
  const int abs_exp = sci_exp < 0 ? -sci_exp : sci_exp;
  p[0] = first;
  p[1] = '.';
  next.store(p + 2);
  char* x = p + (many ? n + 1 : 1);
  x[0] = 'e';
  x[1] = sci_exp < 0 ? '-' : '+';
  if (abs_exp >= 100) {
    x[2] = static_cast<char>('0' + abs_exp / 100);
    ++x;
  }
  const int last2 = abs_exp % 100;
  x[2] = static_cast<char>('0' + last2 / 10);
  x[3] = static_cast<char>('0' + last2 % 10);
  return x + 4;
}

/// A fixed form with zeros after the digits of a value at or beyond 2^53 is where to_chars
/// could differ from "the digits, then zeros": it is rare and left to to_chars itself.
inline bool leftToToChars(int e, int n) {
  return e > 0 && n + e > 15 && n + e <= n + (n > 1 ? 1 : 0) + 4;
}

/// Schubfach's exact answer for every finite double, laid out with D.
template <class D>
char* writeExact(char* first, double v) {
  u64 bits;
  std::memcpy(&bits, &v, sizeof bits);
  const u64 t = bits & (kCMin - 1);
  const int bq = static_cast<int>(bits >> (kP - 1)) & 0x7ff;
  if (bq == 0x7ff) return std::to_chars(first, first + kShortestDoubleMaxChars, v).ptr;
  char* p = first;
  if (bits >> 63) *p++ = '-';
  Decimal d;
  if (bq != 0) {
    const int mq = -kQMin + 1 - bq;  // -q
    const u64 c = kCMin | t;
    if (0 < mq && mq < kP && ((c >> mq) << mq) == c) {
      d = {c >> mq, 0};  // an integer below 2^53: its own digits are the shortest
    } else {
      d = toDecimal(-mq, c);
    }
  } else if (t != 0) {
    d = toDecimal(kQMin, t);  // subnormal
  } else {
    *p++ = '0';
    return p;
  }
  // Drop the trailing zeros (the digits are the shortest; the zeros are the exponent's).
  while (d.f % 10 == 0) {
    d.f /= 10;
    ++d.e;
  }
  const int n = digitCount(d.f);
  if (leftToToChars(d.e, n)) return std::to_chars(first, first + kShortestDoubleMaxChars, v).ptr;
  // The digits of f followed by zeros to 17 places: the first digit, then sixteen.
  const u64 f17 = d.f * kPow10[17 - n];
  const u64 lead = f17 / 10000000000000000ull;
  return place(p, static_cast<char>('0' + lead), D::of(f17 - lead * 10000000000000000ull), d.e, n);
}

/// 10^-k as G = 4 g(k) (pow10_table.h's 126-bit g, shifted to fill 128 bits): hi and lo words.
struct Pow10Words {
  u64 hi, lo;
};
constexpr auto makePow10Words() {
  std::array<Pow10Words, detail::kPow10KMax - detail::kPow10KMin + 1> t{};
  for (int k = detail::kPow10KMin; k <= detail::kPow10KMax; ++k) {
    const int i = 2 * (k - detail::kPow10KMin);
    const u64 g1 = detail::kPow10G[i], g0 = detail::kPow10G[i + 1];  // g = g1 2^63 + g0
    t[static_cast<std::size_t>(k - detail::kPow10KMin)] = {(g1 << 1) | (g0 >> 62), g0 << 2};
  }
  return t;
}
inline constexpr auto kPow10Words = makePow10Words();

/// The fixed point of the scaled value below: its integer part is in bits 64 + kPoint and up of
/// the 192-bit product, so that c's pre-shift sigma stays in 5..8 for every exponent.
constexpr int kPoint = 8;
/// The fast path decides only when its comparisons clear their error (< 2 units of 2^-64, see
/// writeShortest) by this many units; otherwise the exact path does.
constexpr u64 kMargin = 1024;

/// |a - b| <= kMargin, for unsigned a, b.
inline bool within(u64 a, u64 b) {
  return a - b + kMargin <= 2 * kMargin;
}

}  // namespace

namespace detail {
char* writeShortestExact(char* first, double v) {
  return writeExact<Digits>(first, v);
}
char* writeShortestPortable(char* first, double v);
}  // namespace detail

namespace {

/// The fast path, for the normal doubles with regular spacing that are not integers below
/// 2^53 (all but a few cells of a run): one 64 x 128-bit product instead of Schubfach's three
/// round-to-odd ones, and no division. Returns nullptr where it declines.
///
/// With v = c 2^q (2^52 <= c < 2^53) and k = floor(log10 2^q), so that 10^k <= 2^q < 10^(k+1),
/// the value on the scale of one digit fewer, v' = v 10^-(k+1), lies in [2^52 / 10, 2^53) and
/// the rounding interval is v' +- h with h = 2^(q-1) 10^-(k+1) in [0.05, 0.5) (its ends belong
/// to it when c is even). Any decimal shorter than those on the 10^k grid is a multiple of
/// 10^(k+1), and of these at most one lies in an interval narrower than 1: floor(v') when
/// frac(v') < h, or floor(v') + 1 when 1 - frac(v') < h. Then that one, its trailing zeros
/// dropped, is the shortest (Schubfach picks it too). Otherwise on
/// the 10^k grid the interval (at least 1 wide) holds the nearest multiple, round(10 v'), which
/// is Schubfach's choice among the two candidates around v.
///
/// v' is computed as c 2^sigma G / 2^(128 + kPoint) with G = 4 g(k+1) >= the exact 10^-(k+1)
/// scaled, G - G_exact <= 4: the integer part and 64 bits of fraction F come out within
/// (v' - 2^-64, v' + 2^-73), and h (from G's high word) within 1 unit of 2^-64. The three
/// decisions (frac < h, 1 - frac < h, frac(10 frac) against 1/2) are taken only when they
/// clear that error by kMargin units; an exact tie or an interval's end on a decimal (short
/// binary fractions, e.g. 0.75 * 2^-30) falls back to Schubfach, which is exact.
/// The fast path's decimal of v: m17 (17 digits, the last of them at 10^e17) on the 10^k grid,
/// the shortest's digits followed by zeros. False where the fast path declines.
[[gnu::always_inline]] inline bool fastDecimal(double v, u64& m17, int& e17) {
  u64 bits;
  std::memcpy(&bits, &v, sizeof bits);
  const u64 t = bits & (kCMin - 1);
  const int bq = static_cast<int>(bits >> (kP - 1)) & 0x7ff;
  const int q = bq - 1075;
  const u64 c = kCMin | t;
  const bool integer = -q > 0 && -q < kP && ((c >> -q) << -q) == c;
  const int k = floorLog10Pow2(q);
  // Zero, subnormals, inf and nan, the powers of two (irregular spacing), the integers and
  // beyond 10^292 (no g(k + 1)).
  if (bq == 0 || bq == 0x7ff || t == 0 || integer || k + 1 > detail::kPow10KMax) [[unlikely]]
    return false;
  const int sigma = q + floorLog2Pow10(-(k + 1)) + 1 + kPoint;  // 5..8
  const Pow10Words g = kPow10Words[static_cast<std::size_t>(k + 1 - detail::kPow10KMin)];
  const u64 cs = c << sigma;
  const u128 lo = static_cast<u128>(cs) * g.lo;
  const u128 hi = static_cast<u128>(cs) * g.hi + static_cast<u64>(lo >> 64);
  const u64 hi1 = static_cast<u64>(hi >> 64), hi0 = static_cast<u64>(hi);
  const u64 whole = hi1 >> kPoint;                            // floor(v')
  const u64 frac = (hi1 << (64 - kPoint)) | (hi0 >> kPoint);  // frac(v') 2^64
  const u64 h = g.hi >> (kPoint + 1 - sigma);                 // h 2^64
  const u64 rest = 0 - frac;                                  // (1 - frac(v')) 2^64
  const bool lower_in = frac < h;
  const bool upper_in = (frac != 0) & (rest < h);
  const bool shorter = lower_in | upper_in;
  // The 10^k digit after floor(v'): floor(10 frac), rounded by what is left.
  const u128 tenths = static_cast<u128>(frac) * 10;
  const u64 digit = static_cast<u64>(tenths >> 64), beyond = static_cast<u64>(tenths);
  const bool near_lower = within(frac, h), near_upper = within(rest, h);
  const bool near_half = within(beyond, u64{1} << 63);
  if (near_lower | near_upper | (!shorter & near_half)) [[unlikely]]
    return false;
  // The answer on the 10^k grid (16 or 17 digits; no branch on which case, they are as good as
  // random from one cell to the next).
  const u64 mask = 0 - static_cast<u64>(shorter);
  const u64 m = 10 * whole + ((static_cast<u64>(upper_in) * 10) & mask) +
                ((digit + static_cast<u64>(beyond > (u64{1} << 63))) & ~mask);
  const bool sixteen = m < 10000000000000000ull;
  m17 = sixteen ? m * 10 : m;
  e17 = k - static_cast<int>(sixteen);  // the exponent of m17's last digit
  return true;
}

/// The characters of the fast path's decimal m17 10^e17 of a value with these bits; nullptr
/// where to_chars could lay it out otherwise (leftToToChars).
template <class D>
[[gnu::always_inline]] inline char* writeDecimal(char* first, u64 bits, u64 m17, int e17) {
  // 17 digits = the lead, then two halves of 8 (the lead's division is on the upper 9 only).
  const u64 upper = m17 / 100000000;
  const u64 lead = upper / 100000000;
  const D next = D::of(upper - lead * 100000000, m17 - upper * 100000000);
  // The significant digits end at the last digit that is not zero (bit i of nz is digit i + 2;
  // the lead is never zero).
  const unsigned nz = next.nonzero();
  const int n = nz != 0 ? 33 - __builtin_clz(nz) : 1;
  const int e = e17 + 17 - n;
  if (leftToToChars(e, n)) [[unlikely]]
    return nullptr;
  char* p = first;
  *p = '-';
  p += bits >> 63;
  return place(p, static_cast<char>('0' + lead), next, e, n);
}

template <class D>
[[gnu::always_inline]] inline char* writeFast(char* first, double v) {
  u64 m17;
  int e17;
  if (!fastDecimal(v, m17, e17)) return nullptr;
  return writeDecimal<D>(first, std::bit_cast<u64>(v), m17, e17);
}

#if QUADTRACK_SHORTEST_AVX512
#define QUADTRACK_AVX512 gnu::target("avx512f,avx512dq")
/// The high 64 bits of a b in each lane, from four 32 x 32-bit products.
[[QUADTRACK_AVX512, gnu::always_inline]] inline __m512i mulHigh8(__m512i a, __m512i b) {
  const __m512i low32 = _mm512_set1_epi64(0xffffffff);
  const __m512i ah = _mm512_srli_epi64(a, 32), bh = _mm512_srli_epi64(b, 32);
  const __m512i ll = _mm512_mul_epu32(a, b), lh = _mm512_mul_epu32(a, bh);
  const __m512i hl = _mm512_mul_epu32(ah, b), hh = _mm512_mul_epu32(ah, bh);
  const __m512i mid =
      _mm512_add_epi64(_mm512_add_epi64(_mm512_srli_epi64(ll, 32), _mm512_and_si512(lh, low32)),
                       _mm512_and_si512(hl, low32));
  return _mm512_add_epi64(_mm512_add_epi64(hh, _mm512_srli_epi64(lh, 32)),
                          _mm512_add_epi64(_mm512_srli_epi64(hl, 32), _mm512_srli_epi64(mid, 32)));
}
/// |a - b| <= kMargin in each lane (within()).
[[QUADTRACK_AVX512, gnu::always_inline]] inline __mmask8 within8(__m512i a, __m512i b) {
  return _mm512_cmple_epu64_mask(
      _mm512_add_epi64(_mm512_sub_epi64(a, b), _mm512_set1_epi64(static_cast<long long>(kMargin))),
      _mm512_set1_epi64(static_cast<long long>(2 * kMargin)));
}
/// fastDecimal for up to 8 values in the lanes of 512-bit registers: the same integer
/// operations on the same 64-bit words (a 64 x 64-bit product's high word from four 32-bit
/// ones), so each lane decides as fastDecimal does and gives the same m17 and e17.
[[QUADTRACK_AVX512]] void fastDecimals8(const double* v, int n, ShortestBatch& b, int at) {
  using I = long long;
  const __mmask8 live = n >= 8 ? 0xff : static_cast<__mmask8>((1u << n) - 1);
  const __m512i zero = _mm512_setzero_si512(), one = _mm512_set1_epi64(1);
  const __m512i ten = _mm512_set1_epi64(10);
  const __m512i bits = _mm512_maskz_loadu_epi64(live, v);
  const __m512i t = _mm512_and_si512(bits, _mm512_set1_epi64(static_cast<I>(kCMin - 1)));
  const __m512i bq = _mm512_and_si512(_mm512_srli_epi64(bits, kP - 1), _mm512_set1_epi64(0x7ff));
  const __m512i c = _mm512_or_si512(t, _mm512_set1_epi64(static_cast<I>(kCMin)));
  const __m512i mq = _mm512_sub_epi64(_mm512_set1_epi64(1075), bq);  // -q
  const __mmask8 small =
      _mm512_cmpgt_epi64_mask(mq, zero) & _mm512_cmplt_epi64_mask(mq, _mm512_set1_epi64(kP));
  const __mmask8 integer =
      small & _mm512_cmpeq_epi64_mask(_mm512_sllv_epi64(_mm512_srlv_epi64(c, mq), mq), c);
  // What depends on the exponents alone: from the last call on this group when its exponents
  // are the same (a run's columns keep theirs for many rows), else computed and kept.
  const __m512i tag = _mm512_add_epi64(bq, one);
  __m512i k, sigma, g_hi, g_lo, h;
  __mmask8 exponent_declines;
  const __mmask8 changed = _mm512_mask_cmpneq_epi64_mask(live, tag, _mm512_load_si512(b.tag + at));
  if (changed == 0) [[likely]] {
    k = _mm512_load_si512(b.k + at);
    sigma = _mm512_load_si512(b.sigma + at);
    g_hi = _mm512_load_si512(b.g_hi + at);
    g_lo = _mm512_load_si512(b.g_lo + at);
    h = _mm512_load_si512(b.h + at);
    exponent_declines = b.exponent_declines[at / 8];
    ++b.groups_reused;
  } else {
    const __m512i q = _mm512_sub_epi64(zero, mq);
    k = _mm512_srai_epi64(_mm512_mullo_epi64(q, _mm512_set1_epi64(661'971'961'083)), 41);
    const __m512i k1 = _mm512_add_epi64(k, one);
    // Zero and subnormals, inf and nan, beyond 10^292 (no g(k + 1)).
    exponent_declines = _mm512_cmpeq_epi64_mask(bq, zero) |
                        _mm512_cmpeq_epi64_mask(bq, _mm512_set1_epi64(0x7ff)) |
                        _mm512_cmpgt_epi64_mask(k1, _mm512_set1_epi64(detail::kPow10KMax));
    const __m512i log2 = _mm512_srai_epi64(
        _mm512_mullo_epi64(_mm512_sub_epi64(zero, k1), _mm512_set1_epi64(913'124'641'741)), 38);
    sigma = _mm512_add_epi64(_mm512_add_epi64(q, log2), _mm512_set1_epi64(1 + kPoint));
    // The table's words (index 0 for the lanes declined by their exponent or holding nothing).
    const __m512i index = _mm512_maskz_sub_epi64(static_cast<__mmask8>(live & ~exponent_declines),
                                                 k1, _mm512_set1_epi64(detail::kPow10KMin));
    const __m512i word = _mm512_slli_epi64(index, 1);
    const auto* table = reinterpret_cast<const I*>(kPow10Words.data());
    // Only the lanes whose exponent changed look up the table.
    g_hi = _mm512_mask_i64gather_epi64(_mm512_load_si512(b.g_hi + at), changed, word, table, 8);
    g_lo = _mm512_mask_i64gather_epi64(_mm512_load_si512(b.g_lo + at), changed,
                                       _mm512_add_epi64(word, one), table, 8);
    h = _mm512_srlv_epi64(g_hi, _mm512_sub_epi64(_mm512_set1_epi64(kPoint + 1), sigma));
    _mm512_store_si512(b.tag + at, _mm512_maskz_mov_epi64(live, tag));
    _mm512_store_si512(b.k + at, k);
    _mm512_store_si512(b.sigma + at, sigma);
    _mm512_store_si512(b.g_hi + at, g_hi);
    _mm512_store_si512(b.g_lo + at, g_lo);
    _mm512_store_si512(b.h + at, h);
    b.exponent_declines[at / 8] = exponent_declines;
  }
  // The powers of two (irregular spacing) and the integers below 2^53 too.
  const __mmask8 special = exponent_declines | _mm512_cmpeq_epi64_mask(t, zero) | integer;
  const __m512i cs = _mm512_sllv_epi64(c, sigma);
  const __m512i lo_high = mulHigh8(cs, g_lo);
  const __m512i p_low = _mm512_mullo_epi64(cs, g_hi);
  const __m512i hi0 = _mm512_add_epi64(p_low, lo_high);
  const __m512i hi1 =
      _mm512_mask_add_epi64(mulHigh8(cs, g_hi), _mm512_cmplt_epu64_mask(hi0, p_low),  // the carry
                            mulHigh8(cs, g_hi), one);
  const __m512i whole = _mm512_srli_epi64(hi1, kPoint);
  const __m512i frac =
      _mm512_or_si512(_mm512_slli_epi64(hi1, 64 - kPoint), _mm512_srli_epi64(hi0, kPoint));
  const __m512i rest = _mm512_sub_epi64(zero, frac);
  const __mmask8 lower_in = _mm512_cmplt_epu64_mask(frac, h);
  const __mmask8 upper_in = _mm512_test_epi64_mask(frac, frac) & _mm512_cmplt_epu64_mask(rest, h);
  const __mmask8 shorter = lower_in | upper_in;
  // 10 frac = digit 2^64 + beyond, as 8 frac + 2 frac.
  const __m512i eight = _mm512_slli_epi64(frac, 3);
  const __m512i beyond = _mm512_add_epi64(eight, _mm512_slli_epi64(frac, 1));
  __m512i digit = _mm512_add_epi64(_mm512_srli_epi64(frac, 61), _mm512_srli_epi64(frac, 63));
  digit = _mm512_mask_add_epi64(digit, _mm512_cmplt_epu64_mask(beyond, eight), digit, one);
  const __m512i half = _mm512_set1_epi64(static_cast<I>(u64{1} << 63));
  const __mmask8 decline = special | within8(frac, h) | within8(rest, h) |
                           (static_cast<__mmask8>(~shorter) & within8(beyond, half));
  const __m512i rounded =
      _mm512_mask_add_epi64(digit, _mm512_cmpgt_epu64_mask(beyond, half), digit, one);
  __m512i m = _mm512_mullo_epi64(whole, ten);
  m = _mm512_mask_add_epi64(m, static_cast<__mmask8>(~shorter), m, rounded);
  m = _mm512_mask_add_epi64(m, upper_in, m, ten);  // upper_in implies shorter
  const __mmask8 sixteen = _mm512_cmplt_epu64_mask(m, _mm512_set1_epi64(10000000000000000));
  _mm512_store_si512(b.m17 + at, _mm512_mask_mullo_epi64(m, sixteen, m, ten));
  _mm512_store_si512(b.e17 + at, _mm512_mask_sub_epi64(k, sixteen, k, one));
  b.decided |= static_cast<std::uint64_t>(static_cast<__mmask8>(live & ~decline)) << at;
}
#undef QUADTRACK_AVX512

bool cpuHasAvx512() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
}
#else
bool cpuHasAvx512() {
  return false;
}
#endif

std::atomic<bool>& vectorised() {
  static std::atomic<bool> on{cpuHasAvx512()};
  return on;
}

}  // namespace

char* writeShortest(char* first, double v) {
  if (char* end = writeFast<Digits>(first, v)) return end;
  return writeExact<Digits>(first, v);
}

void prepareShortest(const double* v, int n, ShortestBatch& b) {
  if (n < 0 || n > ShortestBatch::kCapacity)
    throw std::invalid_argument("prepareShortest: " + std::to_string(n) +
                                " values, a batch holds 0 to " +
                                std::to_string(ShortestBatch::kCapacity));
  b.decided = 0;
#if QUADTRACK_SHORTEST_AVX512
  if (vectorised().load(std::memory_order_relaxed)) {
    for (int at = 0; at < n; at += 8)
      fastDecimals8(v + at, n - at, b, at);
    return;
  }
#endif
  for (int i = 0; i < n; ++i) {
    int e17 = 0;
    const bool decided = fastDecimal(v[i], b.m17[i], e17);
    b.e17[i] = e17;
    b.decided |= static_cast<std::uint64_t>(decided) << i;
  }
}

char* writePrepared(char* first, double v, const ShortestBatch& b, int i) {
  if ((b.decided >> i) & 1) {
    if (char* end = writeDecimal<Digits>(first, std::bit_cast<u64>(v), b.m17[i],
                                         static_cast<int>(b.e17[i])))
      return end;
  }
  return writeExact<Digits>(first, v);  // where the fast path declined (it would again)
}

namespace detail {
char* writeShortestPortable(char* first, double v) {
  if (char* end = writeFast<SwarDigits>(first, v)) return end;
  return writeExact<SwarDigits>(first, v);
}
bool shortestBatchVectorised() {
  return vectorised().load(std::memory_order_relaxed);
}
bool setShortestBatchVectorised(bool on) {
  if (on && !cpuHasAvx512()) return false;
  vectorised().store(on, std::memory_order_relaxed);
  return true;
}
void writeSixteenDigits(char* p, unsigned long long x, bool portable) {
  if (portable)
    SwarDigits::of(x).store(p);
  else
    Digits::of(x).store(p);
}
}  // namespace detail

}  // namespace quadtrack
