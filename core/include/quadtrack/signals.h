#pragma once
/// \file signals.h
/// The catalog of signals a viewer can plot: every CSV column (by its column name) and a few
/// derived ones (tracking errors, their norm, the speed), each with its group, its unit and a
/// function that reads it from a logged Sample. Qt-free: the window's signal browser and its
/// plots are built from it, and a test checks that every CSV column is here and reads the value
/// the CSV writes.

#include <string_view>
#include <vector>

#include "quadtrack/simulation.h"

namespace quadtrack {

/// What kind of quantity a signal is: angles and angular rates can be shown in degrees.
enum class SignalKind { kLength, kSpeed, kAngle, kAngularRate, kRotorSpeed, kForce, kTorque };

struct SignalInfo {
  const char* key;       ///< CSV column name, or the derived signal's name ("e_x", "e_norm")
  const char* label;     ///< short label for legends (UTF-8): "x", "φ ref", "|e|"
  const char* group;     ///< browser group: "Position", "Velocity", ...
  const char* quantity;  ///< axis title word: "position", "angle", "error", ...
  const char* unit;      ///< SI unit of value(): "m", "m/s", "rad", "rad/s", "N", "N·m"
  SignalKind kind;
  /// For a reference, the key of the signal it is the reference of (drawn in its colour);
  /// nullptr for measured and derived signals.
  const char* reference_of;
  /// Preferred colour slot (0 blue, 1 red, 2 green, 3 orange, 4 purple, ...; -1 the neutral
  /// colour of norms): x, φ, e_x share slot 0 so the thesis plots keep their colours.
  int colour;
  /// The value in SI units; NaN where the run has none (a reference no controller tracks).
  double (*value)(const Sample&);
};

/// Every signal, grouped, in browser order: position, velocity, attitude, Euler rates,
/// references, rotor speeds, inputs U1..U4, errors.
const std::vector<SignalInfo>& signalCatalog();
/// The signal with this key, or nullptr.
const SignalInfo* findSignal(std::string_view key);

}  // namespace quadtrack
