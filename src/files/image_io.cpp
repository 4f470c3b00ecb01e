#include "raycast/image_io.h"

#include <stdexcept>
#include <string>

#include <stb_image_write.h>

#include "raycast/atomic_write.h"

namespace raycast {

namespace {

void append_bytes(void* context, void* data, int size) {
  auto* bytes = static_cast<std::vector<unsigned char>*>(context);
  const auto* begin = static_cast<const unsigned char*>(data);
  bytes->insert(bytes->end(), begin, begin + size);
}

std::vector<unsigned char> encode_ppm(const Image& image) {
  const std::string header = std::string(image.channels == 3 ? "P6" : "P5") + "\n" +
                             std::to_string(image.width) + " " + std::to_string(image.height) +
                             "\n255\n";
  std::vector<unsigned char> bytes(header.begin(), header.end());
  bytes.insert(bytes.end(), image.pixels.begin(), image.pixels.end());
  return bytes;
}

}  // namespace

std::vector<unsigned char> encode_image(const Image& image, ImageFormat format) {
  if (format == ImageFormat::ppm) return encode_ppm(image);
  std::vector<unsigned char> bytes;
  const int ok = stbi_write_png_to_func(append_bytes, &bytes, image.width, image.height,
                                        image.channels, image.pixels.data(),
                                        image.width * image.channels);
  if (ok == 0) throw std::runtime_error("PNG encoding failed");
  return bytes;
}

void write_images_atomically(const std::vector<ImageFile>& files, ImageFormat format) {
  std::vector<PendingFile> pending;
  for (const ImageFile& file : files)
    pending.push_back({file.path, [&file, format] { return encode_image(*file.image, format); }});
  write_files_atomically(pending);
}

}  // namespace raycast
