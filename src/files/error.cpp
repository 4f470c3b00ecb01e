#include "raycast/error.h"

namespace raycast {

namespace {
std::string join_message(const std::string& file, const std::string& field,
                         const std::string& problem) {
  std::string message = file;
  if (!field.empty()) message += ": " + field;
  return message + ": " + problem;
}
}  // namespace

InputError::InputError(const std::string& file, const std::string& field,
                       const std::string& problem)
    : std::runtime_error(join_message(file, field, problem)),
      file_(file),
      field_(field),
      problem_(problem) {}

}  // namespace raycast
