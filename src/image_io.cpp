#include "raycast/image_io.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include <stb_image_write.h>
#include <unistd.h>

#include "raycast/error.h"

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

// Writes the bytes to a new file and flushes them to disk; throws InputError on any failure.
void write_file(const std::filesystem::path& path, const std::vector<unsigned char>& bytes,
                const std::filesystem::path& shown_as) {
  std::FILE* out = std::fopen(path.c_str(), "wb");
  if (out == nullptr)
    throw InputError(shown_as.string(), "", std::string("cannot be written (") + std::strerror(errno) + ")");
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), out) == bytes.size() &&
                       std::fflush(out) == 0 && ::fsync(fileno(out)) == 0;
  const int write_errno = errno;
  const bool closed = std::fclose(out) == 0;
  if (!written || !closed)
    throw InputError(shown_as.string(), "", std::string("write failed (") +
                                              std::strerror(written ? errno : write_errno) + ")");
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
  std::vector<std::filesystem::path> temporaries;
  auto remove_temporaries = [&] {
    std::error_code ignored;
    for (const auto& temporary : temporaries) std::filesystem::remove(temporary, ignored);
  };
  try {
    for (const ImageFile& file : files) {
      // Same folder as the target, so the rename below cannot cross file systems.
      std::filesystem::path temporary = file.path;
      temporary.replace_filename("." + file.path.filename().string() + ".tmp-" +
                                 std::to_string(::getpid()));
      temporaries.push_back(temporary);
      write_file(temporary, encode_image(*file.image, format), file.path);
    }
    for (std::size_t k = 0; k < files.size(); ++k) {
      std::error_code error;
      std::filesystem::rename(temporaries[k], files[k].path, error);
      if (error) throw InputError(files[k].path.string(), "", "cannot be written (" + error.message() + ")");
    }
  } catch (...) {
    remove_temporaries();
    throw;
  }
}

}  // namespace raycast
