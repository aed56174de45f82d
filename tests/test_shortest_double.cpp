// writeShortest against the function it replaces: every case compares the bytes with
// std::to_chars(first, last, v) (libstdc++'s Ryu-based shortest form), the CSV's format, for
// the ways shortest_double.cpp has of writing them (the fast path with its exact fallback, the
// exact path alone, both with the portable digit layout, and a batch's, with the AVX-512 lanes
// where the CPU has them and without).
#include <gtest/gtest.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "quadtrack/shortest_double.h"

namespace {

using quadtrack::kShortestDoubleMaxChars;
using quadtrack::writeShortest;

std::string reference(double v) {
  char buf[64];
  return std::string(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
}

using Writer = char* (*)(char*, double);

std::string ours(double v, Writer write = writeShortest) {
  // Guard bytes on both sides: writeShortest may write scratch only within its 24 bytes.
  char buf[8 + kShortestDoubleMaxChars + 8];
  std::memset(buf, '#', sizeof buf);
  char* end = write(buf + 8, v);
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(buf[i], '#') << "wrote before first for " << reference(v);
    EXPECT_EQ(buf[8 + kShortestDoubleMaxChars + i], '#')
        << "wrote past 24 bytes for " << reference(v);
  }
  return std::string(buf + 8, end);
}

/// The scalar fast path's decisions on a batch's values, copied out lane by lane.
struct Decisions {
  std::uint64_t decided = 0;
  std::vector<std::uint64_t> m17;
  std::vector<std::int64_t> e17;
  static Decisions of(const quadtrack::ShortestBatch& b, int n) {
    return {b.decided, {b.m17, b.m17 + n}, {b.e17, b.e17 + n}};
  }
};
/// The lanes among the first n where a batch prepared with the AVX-512 lanes decides otherwise
/// than the scalar fast path did, or with other digits. The decisions are compared as masks: a
/// per-lane `bool != bool` of the two masks' bits, inlined in the comparison loops below, was
/// compiled by GCC 12.2 at -O2 and -O3 so that equal bits were reported as different (seen in
/// the assembly: the jump took the scalar bit alone); clang 14 and GCC at -O0 were right.
std::vector<int> disagreements(const quadtrack::ShortestBatch& lanes, const Decisions& scalar,
                               int n) {
  std::vector<int> at;
  const std::uint64_t live = n >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << n) - 1;
  const std::uint64_t both = lanes.decided & scalar.decided & live;
  const std::uint64_t either = (lanes.decided | scalar.decided) & live;
  for (int i = 0; i < n; ++i) {
    const std::uint64_t bit = std::uint64_t{1} << i;
    const auto k = static_cast<std::size_t>(i);
    if ((either & bit) != (both & bit) ||
        ((both & bit) != 0 && (lanes.m17[i] != scalar.m17[k] || lanes.e17[i] != scalar.e17[k])))
      at.push_back(i);
  }
  return at;
}
std::string decisionText(std::uint64_t decided, int i, std::uint64_t m17, std::int64_t e17) {
  return std::string(((decided >> i) & 1) ? "decided " : "declined ") + std::to_string(m17) + "e" +
         std::to_string(e17);
}

/// Counts the mismatches and reports the first few with the double's bits. Every value is also
/// written from a batch (prepareShortest, writePrepared) with the AVX-512 lanes and without:
/// the values are gathered into batches of 1, 2, ..., 48, 1, ... values, so that every lane
/// and every partly filled last vector is met.
struct Comparison {
  long checked = 0, mismatches = 0;
  std::vector<std::pair<double, std::string>> pending;
  int batch_size = 1;
  void check(double v) {
    ++checked;
    const std::string want = reference(v);
    const std::pair<const char*, Writer> writers[] = {
        {"writeShortest", writeShortest},
        {"the exact path", quadtrack::detail::writeShortestExact},
        {"the portable layout", quadtrack::detail::writeShortestPortable}};
    for (const auto& [name, write] : writers) {
      const std::string got = ours(v, write);
      if (want == got) continue;
      report(v, want, name, got);
    }
    pending.emplace_back(v, want);
    if (static_cast<int>(pending.size()) == batch_size) writeBatch();
  }
  /// The mismatches so far, the values still gathered for a batch included.
  long failures() {
    writeBatch();
    return mismatches;
  }
  ~Comparison() { writeBatch(); }

 private:
  void report(double v, const std::string& want, const char* name, const std::string& got) {
    if (++mismatches <= 5)
      ADD_FAILURE() << "bits 0x" << std::hex << std::bit_cast<std::uint64_t>(v) << ": to_chars '"
                    << want << "', " << name << " '" << got << "'";
  }
  void writeBatch() {
    if (pending.empty()) return;
    const bool vectorised = quadtrack::detail::shortestBatchVectorised();
    std::vector<double> values;
    for (const auto& p : pending)
      values.push_back(p.first);
    const int n = static_cast<int>(values.size());
    Decisions without;  // the fast path's decisions, one value after the other
    for (const bool lanes : {false, true}) {
      if (!quadtrack::detail::setShortestBatchVectorised(lanes)) continue;  // no AVX-512 here
      quadtrack::ShortestBatch batch;
      quadtrack::prepareShortest(values.data(), n, batch);
      if (!lanes) {
        without = Decisions::of(batch, n);
      } else {
        // The lanes decide as the scalar fast path does, with the same digits: a lane that
        // declined more often would still write the right bytes (by the exact path).
        for (const int i : disagreements(batch, without, n)) {
          const auto k = static_cast<std::size_t>(i);
          report(values[k], pending[k].second, "the AVX-512 lanes' decimal",
                 decisionText(batch.decided, i, batch.m17[i], batch.e17[i]) + " against " +
                     decisionText(without.decided, i, without.m17[k], without.e17[k]));
        }
        if (n < 64) {
          EXPECT_EQ(batch.decided >> n, 0u) << "lanes past the batch's values";
        }
      }
      for (std::size_t i = 0; i < values.size(); ++i) {
        char buf[8 + kShortestDoubleMaxChars + 8];
        std::memset(buf, '#', sizeof buf);
        char* end = quadtrack::writePrepared(buf + 8, values[i], batch, static_cast<int>(i));
        const bool guarded =
            std::string(buf, 8) == std::string(8, '#') &&
            std::string(buf + 8 + kShortestDoubleMaxChars, 8) == std::string(8, '#');
        const std::string got(buf + 8, end);
        if (got != pending[i].second || !guarded)
          report(values[i], pending[i].second,
                 lanes ? "a batch with AVX-512 lanes" : "a batch without lanes",
                 guarded ? got : got + " (wrote outside its 24 bytes)");
      }
    }
    quadtrack::detail::setShortestBatchVectorised(vectorised);
    pending.clear();
    batch_size = batch_size % quadtrack::ShortestBatch::kCapacity + 1;
  }
};

TEST(ShortestDouble, SpecialValuesAndTheLimitsAreToCharsBytes) {
  Comparison c;
  const double inf = std::numeric_limits<double>::infinity();
  for (double v : {0.0,
                   -0.0,
                   inf,
                   -inf,
                   std::numeric_limits<double>::quiet_NaN(),
                   -std::numeric_limits<double>::quiet_NaN(),
                   std::numeric_limits<double>::max(),
                   std::numeric_limits<double>::min(),
                   std::numeric_limits<double>::denorm_min(),
                   -std::numeric_limits<double>::max(),
                   std::numeric_limits<double>::epsilon(),
                   1.0,
                   0.1,
                   0.2,
                   0.3,
                   1.0 / 3,
                   2.0 / 3,
                   100.0,
                   1e-5,
                   1e-4,
                   0.001,
                   123456.789,
                   1e15,
                   1e16,
                   1e17,
                   1e22,
                   1e23,
                   9007199254740992.0,
                   9007199254740993.0,
                   5e-324})
    c.check(v);
  EXPECT_EQ(c.failures(), 0);
  // Hand-checked forms of the layout's branches (fixed with zeros, point inside, "0.000",
  // scientific with two and three exponent digits, the sign).
  EXPECT_EQ(ours(1200.0), "1200");
  EXPECT_EQ(ours(-12.5), "-12.5");
  EXPECT_EQ(ours(0.000125), "0.000125");
  EXPECT_EQ(ours(0.0000125), "1.25e-05");
  EXPECT_EQ(ours(1e-4), "1e-04");
  EXPECT_EQ(ours(1.5e300), "1.5e+300");
  EXPECT_EQ(ours(-0.0), "-0");
  EXPECT_EQ(ours(5e-324), "5e-324");
}

TEST(ShortestDouble, EveryPowerOfTwoAndItsNeighboursAreToCharsBytes) {
  // The powers of two are where the rounding interval is asymmetric (the irregular spacing of
  // Schubfach's figure 7); every binary exponent, normal and subnormal.
  Comparison c;
  for (int e = -1074; e <= 1023; ++e) {
    const double v = std::ldexp(1.0, e);
    for (double w : {v, std::nextafter(v, 0.0), std::nextafter(v, 2 * v), 3 * v, 5 * v})
      if (std::isfinite(w)) {
        c.check(w);
        c.check(-w);
      }
  }
  EXPECT_EQ(c.failures(), 0) << c.checked << " checked";
}

TEST(ShortestDouble, TheSubnormalsAtBothEndsAreToCharsBytes) {
  // The smallest ones have one or two digits (5e-324, 1e-323, 8e-323: the one-digit-fewer
  // candidate must be tried below s = 100 too); the largest border the normal range.
  Comparison c;
  for (std::uint64_t t = 1; t <= 200000; ++t) {
    c.check(std::bit_cast<double>(t));
    c.check(std::bit_cast<double>(0x000fffffffffffffull - t + 1));
  }
  EXPECT_EQ(c.failures(), 0) << c.checked << " checked";
}

TEST(ShortestDouble, PowersOfTenIntegersAndDecimalFractionsAreToCharsBytes) {
  // Values whose shortest form is short (trailing zeros dropped, fixed against scientific at
  // their tie), the integers below and beyond 2^53 (the fixed form with zeros after the digits
  // is left to to_chars there) and the CSV's times (k * 0.001).
  Comparison c;
  for (int k = -325; k <= 309; ++k) {
    const double v = std::pow(10.0, k);
    for (double w : {v, std::nextafter(v, 0.0), std::nextafter(v, 2 * v), 1.5 * v, 9.5 * v})
      if (std::isfinite(w)) c.check(w);
  }
  for (long i = -100000; i <= 100000; ++i) {
    c.check(static_cast<double>(i));
    c.check(i * 0.001);
    c.check(i / 7.0);
    c.check(i * 1e15);
    c.check(i * 1e17);
  }
  EXPECT_EQ(c.failures(), 0) << c.checked << " checked";
}

TEST(ShortestDouble, ShortBinaryFractionsAreToCharsBytes) {
  // m 2^e with a short m: the rounding interval's ends are short binary fractions too, and
  // often exact decimals one digit shorter than the value (an end that belongs to the interval
  // when m is even), or the value sits exactly halfway on the 10^k grid. There the fast path
  // declines (its comparisons do not clear their error) and Schubfach decides: for 213 596 of
  // these 1 932 000 values (counted when the test was written; of the random bit patterns
  // below, the 8 836 between 2^42 and 2^56 whose last bits make such a tie or end).
  Comparison c;
  for (long m = 1; m <= 4000; ++m)
    for (int e = -80; e <= 80; ++e) {
      const double v = std::ldexp(static_cast<double>(m), e);
      c.check(v);
      c.check(std::nextafter(v, 0.0));
      c.check(std::nextafter(v, 2 * v));
    }
  EXPECT_EQ(c.failures(), 0) << c.checked << " checked";
}

TEST(ShortestDouble, EveryEightDigitHalfIsLaidOutRight) {
  // The digit layouts split 16 digits into two 8-digit halves and each into digits by
  // multiply-and-shift steps that hold for x < 10^8 only: every value of each half, in both
  // layouts: x = a 10^8 + (10^8 - 1 - a) for every a, whose expected digits count up in the
  // first half and down in the second (an odometer, checked against snprintf every 2^20 steps).
  long bad = 0;
  char want[17] = "0000000099999999";
  for (std::uint64_t a = 0; a < 100000000; ++a) {
    const std::uint64_t x = a * 100000000 + (99999999 - a);
    if ((a & 0xfffff) == 0) {
      char printed[17];
      std::snprintf(printed, sizeof printed, "%016llu", static_cast<unsigned long long>(x));
      ASSERT_EQ(std::string(printed), std::string(want));
    }
    char sse[16], swar[16];
    quadtrack::detail::writeSixteenDigits(sse, x, false);
    quadtrack::detail::writeSixteenDigits(swar, x, true);
    if ((std::memcmp(sse, want, 16) != 0 || std::memcmp(swar, want, 16) != 0) && ++bad <= 5)
      ADD_FAILURE() << "x = " << want << ": '" << std::string(sse, 16) << "', '"
                    << std::string(swar, 16) << "'";
    for (int i = 7; i >= 0 && ++want[i] > '9'; --i)  // a + 1
      want[i] = '0';
    for (int i = 15; i >= 8 && --want[i] < '0'; --i)  // 10^8 - 1 - (a + 1)
      want[i] = '9';
  }
  EXPECT_EQ(bad, 0);
}

TEST(ShortestDouble, SeededRandomDoublesAreToCharsBytes) {
  // Uniform bit patterns (every exponent alike) and log-uniform magnitudes over the range of a
  // run's columns (1e-25 .. 1e5); 10^6 each. Seeded: the same values on every run. Before
  // it landed the comparison ran on 1.5 x 10^8 of each kind without a mismatch.
  std::mt19937_64 rng(20261220);
  std::uniform_real_distribution<double> decade(-25.0, 5.0);
  Comparison c;
  for (int i = 0; i < 1000000; ++i) {
    const std::uint64_t bits = rng();
    const double v = std::bit_cast<double>(bits);
    if (std::isfinite(v)) c.check(v);
    const double w = std::pow(10.0, decade(rng));
    c.check((bits & 1) ? -w : w);
  }
  EXPECT_EQ(c.failures(), 0) << c.checked << " checked";
}

TEST(ShortestDouble, ABatchHoldsAtMostItsCapacity) {
  quadtrack::ShortestBatch batch;
  double values[quadtrack::ShortestBatch::kCapacity + 1] = {};
  EXPECT_NO_THROW(quadtrack::prepareShortest(values, quadtrack::ShortestBatch::kCapacity, batch));
  EXPECT_NO_THROW(quadtrack::prepareShortest(values, 0, batch));
  EXPECT_EQ(batch.decided, 0u);
  EXPECT_THROW(quadtrack::prepareShortest(values, quadtrack::ShortestBatch::kCapacity + 1, batch),
               std::invalid_argument);
  EXPECT_THROW(quadtrack::prepareShortest(values, -1, batch), std::invalid_argument);
}

}  // namespace

namespace reused {
/// Writes rows through one batch reused from row to row, as a CSV writer does, with the AVX-512
/// lanes where the CPU has them and without; counts the cells whose bytes differ from to_chars
/// and those where the lanes decide otherwise than the scalar fast path.
struct Rows {
  quadtrack::ShortestBatch lanes, scalar;
  long checked = 0, mismatches = 0;
  std::uint64_t groups = 0;  // groups of 8 lanes prepared with the lanes
  void row(const std::vector<double>& v) {
    const int n = static_cast<int>(v.size());
    const bool vectorised = quadtrack::detail::shortestBatchVectorised();
    for (const bool with_lanes : {false, true}) {
      if (!quadtrack::detail::setShortestBatchVectorised(with_lanes)) continue;
      quadtrack::ShortestBatch& b = with_lanes ? lanes : scalar;
      quadtrack::prepareShortest(v.data(), n, b);
      if (with_lanes) groups += static_cast<std::uint64_t>((n + 7) / 8);
      for (int i = 0; i < n; ++i) {
        char buf[kShortestDoubleMaxChars];
        const std::string got(buf,
                              quadtrack::writePrepared(buf, v[static_cast<std::size_t>(i)], b, i));
        ++checked;
        if (got != reference(v[static_cast<std::size_t>(i)]) && ++mismatches <= 5)
          ADD_FAILURE() << (with_lanes ? "lanes" : "scalar") << ", cell " << i << ": '" << got
                        << "' where to_chars writes '" << reference(v[static_cast<std::size_t>(i)])
                        << "'";
      }
    }
    quadtrack::detail::setShortestBatchVectorised(vectorised);
    if (!quadtrack::detail::setShortestBatchVectorised(true)) return;
    quadtrack::detail::setShortestBatchVectorised(vectorised);
    // The lanes decide as the scalar fast path does, with the same digits (a lane that declined
    // more often would still write the right bytes, by the exact path).
    const Decisions fast = Decisions::of(scalar, n);
    for (const int i : disagreements(lanes, fast, n)) {
      const auto k = static_cast<std::size_t>(i);
      if (++mismatches <= 5)
        ADD_FAILURE() << "cell " << i << " (" << reference(v[k]) << "): the lanes "
                      << decisionText(lanes.decided, i, lanes.m17[i], lanes.e17[i])
                      << ", the scalar path "
                      << decisionText(fast.decided, i, fast.m17[k], fast.e17[k]);
    }
  }
};
}  // namespace reused

TEST(ShortestDouble, ABatchReusedRowAfterRowKeepsToCharsBytes) {
  // A batch keeps, per group of 8 lanes, the words of its values' exponents for the next call
  // (shortest_double.h). Rows that keep their exponents (the cache used), rows where one lane's
  // exponent changes (its words looked up again, the others kept), values of the same exponent
  // that the fast path must decline (a power of two after 1.5, an integer after 3.5, zero's
  // exponent, inf and nan) and a row count that shrinks and grows between calls: every cell's
  // bytes are to_chars's.
  reused::Rows r;
  std::mt19937_64 rng(20261225);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<double> v(27);
  for (std::size_t i = 0; i < v.size(); ++i)
    v[i] = std::ldexp(1.0 + unit(rng), static_cast<int>(i) - 13) * ((i & 1) ? -1 : 1);
  for (int row = 0; row < 20000; ++row) {
    for (std::size_t i = 0; i < v.size(); ++i) {
      // Most cells drift within their binade; now and then one jumps to another exponent, and
      // one in a while is a value the fast path declines, with the exponent of the row before.
      const double u = unit(rng);
      if (u < 0.03) {
        v[i] = std::ldexp(1.0 + unit(rng), static_cast<int>(unit(rng) * 80) - 40);
      } else if (u < 0.04) {
        int e = 0;
        std::frexp(v[i], &e);
        v[i] = std::ldexp(0.5, e);  // the power of two of the same exponent
      } else if (u < 0.045) {
        v[i] = std::round(v[i] * 1024) / 1024;  // a short binary fraction, maybe an integer
      } else {
        v[i] *= 1 + 1e-4 * (unit(rng) - 0.5);
      }
    }
    if (row % 1000 == 500) v[3] = 3.5;
    if (row % 1000 == 501) v[3] = 3.0;  // an integer with 3.5's exponent
    if (row % 1000 == 502) v[5] = 0.0;
    if (row % 1000 == 503) v[5] = 5e-324;  // a subnormal, zero's biased exponent
    if (row % 1000 == 504) v[7] = std::numeric_limits<double>::infinity();
    if (row % 1000 == 505) v[7] = std::numeric_limits<double>::quiet_NaN();
    if (row % 1000 == 506) v[7] = 1.5;
    std::vector<double> cells = v;
    if (row % 97 == 0) cells.resize(static_cast<std::size_t>(1 + row % 27));  // fewer lanes live
    r.row(cells);
  }
  EXPECT_EQ(r.mismatches, 0) << r.checked << " cells checked";
  const bool vectorised = quadtrack::detail::shortestBatchVectorised();
  const bool has_lanes = quadtrack::detail::setShortestBatchVectorised(true);
  quadtrack::detail::setShortestBatchVectorised(vectorised);
  if (has_lanes) {
    // The cache is used, and not always: the test meets both of its paths.
    EXPECT_GT(r.lanes.groups_reused, r.groups / 4) << r.groups << " groups";
    EXPECT_LT(r.lanes.groups_reused, r.groups) << r.groups << " groups";
  }
}
