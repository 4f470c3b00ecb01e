#include "raycast/image_read.h"

#include <memory>

#include <stb_image.h>

#include "raycast/error.h"

namespace raycast {

Image load_png(const std::filesystem::path& path) {
  int width = 0, height = 0, channels = 0;
  const std::unique_ptr<unsigned char, decltype(&stbi_image_free)> data(
      stbi_load(path.c_str(), &width, &height, &channels, 0), &stbi_image_free);
  if (!data) throw InputError(path.string(), "", std::string("cannot read the image: ") + stbi_failure_reason());
  Image image{width, height, channels, {}};
  image.pixels.assign(data.get(), data.get() + static_cast<std::size_t>(width) * height * channels);
  return image;
}

}  // namespace raycast
