#include "parse.h"

#include <charconv>
#include <cmath>

#include "command.h"
#include "raycast/limits.h"

namespace raycast::cli {

namespace {

// The whole text as a double, or nothing (strtod-style parsing, no trailing garbage).
bool read_double(const std::string& text, double& value) {
  const char* end = text.data() + text.size();
  const auto result = std::from_chars(text.data(), end, value);
  return result.ec == std::errc() && result.ptr == end && !text.empty();
}

std::string quoted(const std::string& text) { return text.empty() ? "\"\"" : text; }

std::string joined(const std::vector<std::string>& names) {
  std::string text;
  for (const std::string& name : names) text += (text.empty() ? "" : ", ") + name;
  return text;
}

}  // namespace

long long parse_positive_whole(const std::string& option, const std::string& text, long long max) {
  long long value = 0;
  const char* end = text.data() + text.size();
  const auto result = std::from_chars(text.data(), end, value);
  if (result.ec != std::errc() || result.ptr != end || value <= 0)
    throw CommandLineError(option + ": must be a positive whole number, got " + quoted(text));
  if (value > max) throw CommandLineError(option + ": must be at most " + std::to_string(max) + ", got " + text);
  return value;
}

double parse_positive_number(const std::string& option, const std::string& text) {
  double value = 0;
  if (!read_double(text, value) || !std::isfinite(value) || !(value > 0))
    throw CommandLineError(option + ": must be a positive finite number, got " + quoted(text));
  if (value < min_positive_size || value > max_coordinate)
    throw CommandLineError(option + ": must be between 1e-60 and 1e60, got " + text);
  return value;
}

Eigen::Vector3d parse_vector3(const std::string& option, const std::string& text) {
  Eigen::Vector3d vector;
  std::size_t start = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const std::size_t comma = text.find(',', start);
    const bool last = axis == 2;
    if (last != (comma == std::string::npos))
      throw CommandLineError(option + ": must be three numbers x,y,z, got " + quoted(text));
    const std::string part = text.substr(start, last ? std::string::npos : comma - start);
    if (!read_double(part, vector[axis]) || !std::isfinite(vector[axis]))
      throw CommandLineError(option + ": must be three finite numbers x,y,z, got " + quoted(text));
    if (std::abs(vector[axis]) > max_coordinate)
      throw CommandLineError(option + ": numbers must be at most 1e60 in magnitude, got " + text);
    start = comma + 1;
  }
  return vector;
}

void check_names(const std::string& option, const std::vector<std::string>& values,
                 const std::vector<std::string>& allowed) {
  for (const std::string& value : values)
    if (std::find(allowed.begin(), allowed.end(), value) == allowed.end())
      throw CommandLineError(option + ": unknown value \"" + value + "\" (expected " + joined(allowed) + ")");
}

}  // namespace raycast::cli
