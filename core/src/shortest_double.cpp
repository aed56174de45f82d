#include "quadtrack/shortest_double.h"

#include <bit>
#include <charconv>
#include <cstdint>
#include <cstring>

#include "pow10_table.h"

namespace quadtrack {
namespace {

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

/// The eight digits of x < 10^8 as ASCII in one word, the first digit in the lowest byte (the
/// order of memory on this little-endian target), leading zeros included. Lane arithmetic in
/// one register (SWAR): x splits into two 4-digit halves (32-bit lanes), each into two 2-digit
/// quarters (16-bit lanes), each into two digits (bytes); no lane overflows into the next
/// (10^4 * 10486 < 2^32, 100 * 103 < 2^16), and q * 10486 >> 20 = q / 100 for q < 10^4,
/// q * 103 >> 10 = q / 10 for q < 100. No byte goes through memory, so nothing waits for a
/// store to be forwarded (the stall that two-digit table stores followed by one wide copy had).
inline u64 eightDigits(std::uint32_t x) {
  const u64 halves = (x / 10000) | (u64{x % 10000} << 32);
  const u64 hundreds = ((halves * 10486) >> 20) & 0x0000007F0000007Full;
  const u64 quarters = hundreds | ((halves - hundreds * 100) << 16);
  const u64 tens = ((quarters * 103) >> 10) & 0x000F000F000F000Full;
  const u64 digits = tens | ((quarters - tens * 10) << 8);
  return digits + 0x3030303030303030ull;
}

inline void store8(char* p, u64 w) {
  std::memcpy(p, &w, 8);
}
inline void store16(char* p, u128 w) {
  std::memcpy(p, &w, 16);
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

/// f 10^e (f > 0 with n <= 17 digits, no trailing zeros) in std::to_chars's plain format, fixed
/// notation when it is not longer than scientific, written at p with wide stores: up to 23
/// bytes at p may be written, the characters beyond the returned end are scratch.
char* layout(char* p, u64 f, int e, int n) {
  // The digits of f followed by zeros to 17 places: the first digit, then two words of 8.
  const u64 f17 = f * kPow10[17 - n];
  const u64 rest = f17 % 10000000000000000ull;
  const char first = static_cast<char>('0' + f17 / 10000000000000000ull);
  const u128 next16 = eightDigits(static_cast<std::uint32_t>(rest / 100000000)) |
                      (static_cast<u128>(eightDigits(static_cast<std::uint32_t>(rest % 100000000)))
                       << 64);  // digits 2..17
  const int sci_exp = e + n - 1;
  const int fixed_len = e >= 0 ? n + e : (n + e > 0 ? n + 1 : 2 - e);
  const int abs_exp = sci_exp < 0 ? -sci_exp : sci_exp;
  const int sci_len = n + (n > 1 ? 1 : 0) + 2 + (abs_exp >= 100 ? 3 : 2);
  if (fixed_len <= sci_len) {
    if (e >= 0) {  // the digits, then zeros ("1200"; at most 17 characters here)
      p[0] = first;
      store16(p + 1, next16);
    } else if (n + e > 0) {          // a point inside the digits ("12.5"), after int_digits of them
      const int int_digits = n + e;  // 1..16
      // Bytes 0..b-1 of next16 stay, the point goes to byte b and the bytes after it move up
      // one (the last one out of the word: p[17]); masks from tables instead of 128-bit shifts
      // by a variable count.
      const int b = int_digits - 1;
      p[0] = first;
      store16(p + 1, (next16 & kPointMasks.below[b]) | kPointMasks.dot[b] |
                         ((next16 << 8) & kPointMasks.above[b]));
      p[17] = static_cast<char>(next16 >> 120);  // the 17th digit, pushed out by the point
    } else {  // "0.000125": at most 3 zeros after the point (else scientific is shorter)
      const int zeros = -(n + e);
      store8(p, 0x3030303030302e30ull);  // "0.000000"
      p[2 + zeros] = first;
      store16(p + 3 + zeros, next16);
    }
    return p + fixed_len;
  }
  // Scientific: "1.25e-05", "3e+100".
  p[0] = first;
  p[1] = '.';
  store16(p + 2, next16);
  char* x = p + (n > 1 ? n + 1 : 1);
  x[0] = 'e';
  x[1] = sci_exp < 0 ? '-' : '+';
  if (abs_exp >= 100) {
    x[2] = static_cast<char>('0' + abs_exp / 100);
    ++x;
  }
  const int last2 = abs_exp % 100;
  x[2] = static_cast<char>('0' + last2 / 10);
  x[3] = static_cast<char>('0' + last2 % 10);
  return p + sci_len;
}

}  // namespace

char* writeShortest(char* first, double v) {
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
  // A fixed form with zeros after the digits of a value at or beyond 2^53 is where to_chars
  // could differ from "the digits, then zeros": it is rare and left to to_chars itself.
  if (d.e > 0 && n + d.e > 15 && n + d.e <= n + (n > 1 ? 1 : 0) + 4)
    return std::to_chars(first, first + kShortestDoubleMaxChars, v).ptr;
  return layout(p, d.f, d.e, n);
}

}  // namespace quadtrack
