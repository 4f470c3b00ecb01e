#pragma once
// The numpy array types the module takes and gives, and their conversions.

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <vector>

#include <Eigen/Core>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

namespace raycast_python {

namespace nb = nanobind;

// Inputs, read in place: the Python layer hands over C-contiguous float64 / int64.
using Vector3In = nb::ndarray<const double, nb::shape<3>, nb::c_contig, nb::device::cpu>;
using Matrix3In = nb::ndarray<const double, nb::shape<3, 3>, nb::c_contig, nb::device::cpu>;
using Matrix4In = nb::ndarray<const double, nb::shape<4, 4>, nb::c_contig, nb::device::cpu>;
using DoublesIn = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using RowsIn = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using FacesIn = nb::ndarray<const std::int64_t, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;

// Outputs, written in place into arrays the Python layer allocated.
template <typename T>
using ArrayOut = nb::ndarray<T, nb::c_contig, nb::device::cpu>;

// A numpy array that takes over a vector's storage (no copy).
template <typename T>
nb::ndarray<nb::numpy, T> to_numpy(std::vector<T>&& values, std::initializer_list<std::size_t> shape) {
  auto* owner = new std::vector<T>(std::move(values));
  nb::capsule release(owner, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  return nb::ndarray<nb::numpy, T>(owner->data(), shape, release);
}

// A (3,) array as an Eigen vector.
inline Eigen::Vector3d to_vector(const Vector3In& v) { return {v(0), v(1), v(2)}; }

// An Eigen vector as a new (3,) numpy array.
inline nb::ndarray<nb::numpy, double> to_numpy(const Eigen::Vector3d& v) {
  return to_numpy(std::vector<double>{v.x(), v.y(), v.z()}, {3});
}

}  // namespace raycast_python
