#pragma once
// The one error type for bad input: it names the file, the field and the problem.

#include <stdexcept>
#include <string>

namespace raycast {

// Bad input: a scene, mesh or output the library cannot use. what() reads
// "FILE: FIELD: PROBLEM" (the field part is left out when there is none).
class InputError : public std::runtime_error {
 public:
  InputError(const std::string& file, const std::string& field, const std::string& problem);

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string file_, field_, problem_;
};

}  // namespace raycast
