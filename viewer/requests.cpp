#include "requests.h"

#include <charconv>
#include <cmath>
#include <set>
#include <vector>

#include "raycast/limits.h"

namespace raycast::viewer {

namespace {

// No value the viewer sends is longer; longer ones are refused before they are parsed.
constexpr std::size_t max_value_length = 200;

// Reads parameters by name, each at most once, and refuses any it was not asked about.
class ParamReader {
 public:
  explicit ParamReader(const QueryParams& params) : params_(params) {}

  const std::string& value(const std::string& name) {
    names_.insert(name);
    const auto count = params_.count(name);
    if (count == 0) throw RequestError(name + ": missing");
    if (count > 1) throw RequestError(name + ": given " + std::to_string(count) + " times");
    const std::string& text = params_.find(name)->second;
    if (text.size() > max_value_length)
      throw RequestError(name + ": longer than " + std::to_string(max_value_length) + " characters");
    return text;
  }

  // After every value() call: any parameter not read is unknown.
  void refuse_unknown() const {
    for (const auto& [name, text] : params_)
      if (!names_.contains(name)) throw RequestError(quoted(name) + ": unknown parameter");
  }

  static std::string quoted(const std::string& text) {
    std::string out = "'";
    for (char c : text.substr(0, 40)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
    return out + (text.size() > 40 ? "...'" : "'");
  }

 private:
  const QueryParams& params_;
  std::set<std::string> names_;
};

double parse_number(const std::string& name, const std::string& text) {
  double value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, error] = std::from_chars(text.data(), end, value);
  if (text.empty() || error != std::errc() || ptr != end)
    throw RequestError(name + ": expected a number, got " + ParamReader::quoted(text));
  if (!std::isfinite(value) || std::abs(value) > max_coordinate)
    throw RequestError(name + ": must be finite and at most 1e60 in magnitude, got " + ParamReader::quoted(text));
  return value;
}

double parse_positive(const std::string& name, const std::string& text) {
  const double value = parse_number(name, text);
  if (!(value >= min_positive_size))
    throw RequestError(name + ": must be a positive number (at least 1e-60), got " + ParamReader::quoted(text));
  return value;
}

Eigen::Vector3d parse_vector(const std::string& name, const std::string& text) {
  std::vector<std::string> parts(1);
  for (char c : text) {
    if (c == ',') parts.emplace_back();
    else parts.back() += c;
  }
  if (parts.size() != 3)
    throw RequestError(name + ": expected three comma-separated numbers, got " + ParamReader::quoted(text));
  return {parse_number(name, parts[0]), parse_number(name, parts[1]), parse_number(name, parts[2])};
}

long long parse_integer(const std::string& name, const std::string& text, long long low, long long high) {
  long long value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, error] = std::from_chars(text.data(), end, value);
  if (text.empty() || error != std::errc() || ptr != end)
    throw RequestError(name + ": expected an integer, got " + ParamReader::quoted(text));
  if (value < low || value > high)
    throw RequestError(name + ": must be in [" + std::to_string(low) + ", " + std::to_string(high) + "], got " +
                       std::to_string(value));
  return value;
}

CameraFields read_camera(ParamReader& reader) {
  CameraFields camera;
  camera.eye = parse_vector("eye", reader.value("eye"));
  camera.look = parse_vector("look", reader.value("look"));
  camera.up = parse_vector("up", reader.value("up"));
  if (camera.look.squaredNorm() == 0) throw RequestError("look: must not be zero");
  if (camera.up.squaredNorm() == 0) throw RequestError("up: must not be zero");
  camera.focal_length = parse_positive("focal_length", reader.value("focal_length"));
  camera.plane_width = parse_positive("plane_width", reader.value("plane_width"));
  camera.plane_height = parse_positive("plane_height", reader.value("plane_height"));
  make_request_camera(camera);  // refuses up parallel to look now, not at render time
  return camera;
}

void read_size(ParamReader& reader, long long max_pixels, int& width, int& height) {
  constexpr long long max_side = 1 << 16;
  width = static_cast<int>(parse_integer("width", reader.value("width"), 1, max_side));
  height = static_cast<int>(parse_integer("height", reader.value("height"), 1, max_side));
  const long long pixels = static_cast<long long>(width) * height;
  if (pixels > max_pixels)
    throw RequestError("width, height: " + std::to_string(width) + "x" + std::to_string(height) + " = " +
                       std::to_string(pixels) + " pixels exceeds the limit of " + std::to_string(max_pixels) +
                       " (raycast view --max-pixels)");
}

}  // namespace

Camera make_request_camera(const CameraFields& fields) {
  try {
    return make_camera(fields.eye, fields.look, fields.up, fields.focal_length, fields.plane_width,
                       fields.plane_height);
  } catch (const std::invalid_argument&) {
    throw RequestError("up: must not be parallel to look");
  }
}

FrameRequest parse_frame_request(const QueryParams& params, long long max_pixels) {
  ParamReader reader(params);
  FrameRequest request;
  request.camera = read_camera(reader);
  read_size(reader, max_pixels, request.width, request.height);
  const std::string& pass = reader.value("pass");
  if (pass == "id") request.pass = Pass::id;
  else if (pass == "depth") request.pass = Pass::depth;
  else if (pass == "normal") request.pass = Pass::normal;
  else throw RequestError("pass: must be id, depth or normal, got " + ParamReader::quoted(pass));
  request.client = reader.value("client");
  if (request.client.empty() || request.client.size() > 32)
    throw RequestError("client: must be 1 to 32 characters");
  for (char c : request.client)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_')
      throw RequestError("client: only letters, digits, '-' and '_', got " + ParamReader::quoted(request.client));
  request.seq = parse_integer("seq", reader.value("seq"), 0, 1LL << 53);
  reader.refuse_unknown();
  return request;
}

ProbeRequest parse_probe_request(const QueryParams& params, long long max_pixels) {
  ParamReader reader(params);
  ProbeRequest request;
  request.camera = read_camera(reader);
  read_size(reader, max_pixels, request.width, request.height);
  request.row = static_cast<int>(parse_integer("row", reader.value("row"), 0, request.height - 1));
  request.col = static_cast<int>(parse_integer("col", reader.value("col"), 0, request.width - 1));
  reader.refuse_unknown();
  return request;
}

const char* pass_name(Pass pass) {
  switch (pass) {
    case Pass::id: return "id";
    case Pass::depth: return "depth";
    case Pass::normal: return "normal";
  }
  return "id";
}

}  // namespace raycast::viewer
