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
    quadtrack::ShortestBatch without;  // the fast path's decisions, one value after the other
    for (const bool lanes : {false, true}) {
      if (!quadtrack::detail::setShortestBatchVectorised(lanes)) continue;  // no AVX-512 here
      quadtrack::ShortestBatch batch;
      quadtrack::prepareShortest(values.data(), n, batch);
      if (!lanes) {
        without = batch;
      } else {
        // The lanes decide as the scalar fast path does, with the same digits: a lane that
        // declined more often would still write the right bytes (by the exact path).
        for (int i = 0; i < n; ++i) {
          const bool decided = (batch.decided >> i) & 1;
          if (decided != (((without.decided >> i) & 1) != 0) ||
              (decided && (batch.m17[i] != without.m17[i] || batch.e17[i] != without.e17[i])))
            report(values[i], pending[static_cast<std::size_t>(i)].second,
                   "the AVX-512 lanes' decimal",
                   (decided ? "decided " : "declined ") + std::to_string(batch.m17[i]) + "e" +
                       std::to_string(batch.e17[i]) + " against " +
                       (((without.decided >> i) & 1) ? "decided " : "declined ") +
                       std::to_string(without.m17[i]) + "e" + std::to_string(without.e17[i]));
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
