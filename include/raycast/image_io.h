#pragma once
// Writing images to disk: whole files or none.

#include <filesystem>
#include <string>
#include <vector>

#include "raycast/render.h"

namespace raycast {

// The file formats raycast writes.
enum class ImageFormat { png, ppm };

// Encodes an image as PNG (through stb_image_write) or as binary PPM (P6 for RGB,
// P5 for grey, as the course writes them).
std::vector<unsigned char> encode_image(const Image& image, ImageFormat format);

// One image to write and where.
struct ImageFile {
  std::filesystem::path path;
  const Image* image;
};

// Writes all the files or none: each goes to a temporary name in the same folder,
// is flushed, and only when every one is complete are they renamed into place.
// On failure the temporaries are removed, earlier files are untouched, and an
// InputError names the file and the problem.
void write_images_atomically(const std::vector<ImageFile>& files, ImageFormat format);

}  // namespace raycast
