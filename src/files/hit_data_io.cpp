#include "raycast/hit_data_io.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>

#include <tinyexr.h>

namespace raycast {

namespace {

// The passes as a table: name, selection flag, values per pixel.
struct PassInfo {
  const char* name;
  bool HitPasses::*selected;
  int components;
};

constexpr PassInfo pass_table[] = {
    {"t", &HitPasses::t, 1},
    {"distance", &HitPasses::distance, 1},
    {"object", &HitPasses::object, 1},
    {"primitive", &HitPasses::primitive, 1},
    {"position", &HitPasses::position, 3},
    {"normal_vector", &HitPasses::normal_vector, 3},
};

// A pass's values as raw bytes with their NPY dtype.
struct PassData {
  const void* data;
  std::size_t bytes;
  const char* dtype;
};

template <typename T>
PassData data_of(const std::vector<T>& values, const char* dtype) {
  return {values.data(), values.size() * sizeof(T), dtype};
}

PassData pass_data(const HitMaps& maps, const std::string& pass) {
  if (pass == "t") return data_of(maps.t, "<f8");
  if (pass == "distance") return data_of(maps.distance, "<f4");
  if (pass == "object") return data_of(maps.object, "<i4");
  if (pass == "primitive") return data_of(maps.primitive, "<i4");
  if (pass == "position") return data_of(maps.position, "<f8");
  if (pass == "normal_vector") return data_of(maps.normal_vector, "<f4");
  throw std::invalid_argument("unknown float pass \"" + pass + "\"");
}

const PassInfo& pass_info(const std::string& pass) {
  for (const PassInfo& info : pass_table)
    if (pass == info.name) return info;
  throw std::invalid_argument("unknown float pass \"" + pass + "\"");
}

// One EXR channel: its name, type and planar values (float or uint32, one per pixel).
struct ExrChannel {
  std::string name;
  int pixel_type;
  std::vector<unsigned char> values;
};

template <typename T>
std::vector<unsigned char> component_bytes(const std::vector<T>& values, int component, int components) {
  static_assert(sizeof(T) == 4 || sizeof(T) == 8);
  const std::size_t pixels = values.size() / components;
  std::vector<unsigned char> bytes(4 * pixels);
  for (std::size_t k = 0; k < pixels; ++k) {
    const T value = values[components * k + component];
    if constexpr (sizeof(T) == 8) {
      const float rounded = static_cast<float>(value);
      std::memcpy(&bytes[4 * k], &rounded, 4);
    } else {
      std::memcpy(&bytes[4 * k], &value, 4);
    }
  }
  return bytes;
}

template <typename T>
void add_channels(std::vector<ExrChannel>& channels, const std::string& name, const std::vector<T>& values,
                  int components, int pixel_type) {
  static const char* const axes[] = {".X", ".Y", ".Z"};
  for (int component = 0; component < components; ++component)
    channels.push_back({components == 1 ? name : name + axes[component], pixel_type,
                        component_bytes(values, component, components)});
}

}  // namespace

const std::vector<std::string>& hit_pass_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> list;
    for (const PassInfo& info : pass_table) list.emplace_back(info.name);
    return list;
  }();
  return names;
}

bool select_hit_pass(HitPasses& passes, const std::string& name) {
  for (const PassInfo& info : pass_table)
    if (name == info.name) {
      passes.*info.selected = true;
      return true;
    }
  return false;
}

std::vector<unsigned char> encode_npy(const HitMaps& maps, const std::string& pass) {
  const PassInfo& info = pass_info(pass);
  const PassData data = pass_data(maps, pass);
  const std::size_t expected = static_cast<std::size_t>(maps.width) * maps.height * info.components;
  if (data.bytes == 0 || data.bytes % expected != 0) throw std::invalid_argument("pass \"" + pass + "\" was not cast");
  std::string shape = "(" + std::to_string(maps.height) + ", " + std::to_string(maps.width) +
                      (info.components == 3 ? ", 3)" : ")");
  std::string header = std::string("{'descr': '") + data.dtype + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // The header is padded with spaces and ends in a newline so that the data starts on a
  // multiple of 64 bytes (NPY format 1.0: magic 6 + version 2 + length 2 bytes before it).
  const std::size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header += '\n';
  std::string prefix("\x93NUMPY\x01\x00", 8);
  prefix += static_cast<char>(header.size() & 0xff);
  prefix += static_cast<char>(header.size() >> 8);
  prefix += header;
  std::vector<unsigned char> bytes(prefix.size() + data.bytes);
  std::memcpy(bytes.data(), prefix.data(), prefix.size());
  std::memcpy(bytes.data() + prefix.size(), data.data, data.bytes);
  return bytes;
}

std::vector<unsigned char> encode_exr(const HitMaps& maps, const HitPasses& passes) {
  std::vector<ExrChannel> channels;
  if (passes.t) add_channels(channels, "t", maps.t, 1, TINYEXR_PIXELTYPE_FLOAT);
  if (passes.distance) add_channels(channels, "distance", maps.distance, 1, TINYEXR_PIXELTYPE_FLOAT);
  if (passes.object) add_channels(channels, "object", maps.object, 1, TINYEXR_PIXELTYPE_UINT);
  if (passes.primitive) add_channels(channels, "primitive", maps.primitive, 1, TINYEXR_PIXELTYPE_UINT);
  if (passes.position) add_channels(channels, "position", maps.position, 3, TINYEXR_PIXELTYPE_FLOAT);
  if (passes.normal_vector) add_channels(channels, "normal_vector", maps.normal_vector, 3, TINYEXR_PIXELTYPE_FLOAT);
  if (channels.empty()) throw std::invalid_argument("no pass asked for");
  const std::size_t pixels = static_cast<std::size_t>(maps.width) * maps.height;
  for (const ExrChannel& channel : channels)
    if (channel.values.size() != 4 * pixels) throw std::invalid_argument("pass \"" + channel.name + "\" was not cast");
  // OpenEXR readers expect the channel list sorted by name.
  std::sort(channels.begin(), channels.end(), [](const ExrChannel& a, const ExrChannel& b) { return a.name < b.name; });

  const int count = static_cast<int>(channels.size());
  std::vector<EXRChannelInfo> infos(count);
  std::vector<int> types(count);
  std::vector<unsigned char*> planes(count);
  for (int k = 0; k < count; ++k) {
    infos[k] = {};
    std::strncpy(infos[k].name, channels[k].name.c_str(), sizeof infos[k].name - 1);
    types[k] = channels[k].pixel_type;
    planes[k] = channels[k].values.data();
  }
  EXRHeader header;
  InitEXRHeader(&header);
  header.num_channels = count;
  header.channels = infos.data();
  header.pixel_types = types.data();
  header.requested_pixel_types = types.data();
  header.compression_type = TINYEXR_COMPRESSIONTYPE_ZIP;
  EXRImage image;
  InitEXRImage(&image);
  image.num_channels = count;
  image.images = planes.data();
  image.width = maps.width;
  image.height = maps.height;

  unsigned char* memory = nullptr;
  const char* error = nullptr;
  const std::size_t size = SaveEXRImageToMemory(&image, &header, &memory, &error);
  const std::unique_ptr<unsigned char, decltype(&std::free)> owned(memory, &std::free);
  if (size == 0) {
    const std::string message = error != nullptr ? error : "unknown error";
    if (error != nullptr) FreeEXRErrorMessage(error);
    throw std::runtime_error("OpenEXR encoding failed: " + message);
  }
  return std::vector<unsigned char>(memory, memory + size);
}

void add_hit_data_files(AtomicFileGroup& group, const std::filesystem::path& folder, const HitMaps& maps,
                        const HitPasses& passes, HitDataFormat format) {
  if (format == HitDataFormat::exr) {
    group.add(folder / "hits.exr", encode_exr(maps, passes));
    return;
  }
  for (const PassInfo& info : pass_table)
    if (passes.*info.selected) group.add(folder / (std::string(info.name) + ".npy"), encode_npy(maps, info.name));
}

}  // namespace raycast
