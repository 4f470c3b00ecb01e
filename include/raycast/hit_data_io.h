#pragma once
// The float passes on disk: NPY (one array per pass, for numpy) and OpenEXR (one
// multi-channel file, for image tools, through tinyexr).

#include <filesystem>
#include <string>
#include <vector>

#include "raycast/atomic_write.h"
#include "raycast/hit_maps.h"

namespace raycast {

// The float data formats.
enum class HitDataFormat { npy, exr };

// The names of the float passes, in HitPasses order: t, distance, object, primitive,
// position, normal_vector.
const std::vector<std::string>& hit_pass_names();

// Sets the pass of that name (one of hit_pass_names()); false for an unknown name.
bool select_hit_pass(HitPasses& passes, const std::string& name);

// One NPY file (format version 1.0, little-endian, C order) holding the named pass:
// shape (height, width) for t, distance, object and primitive, (height, width, 3) for
// position and normal_vector; dtypes <f8, <f4, <i4, <i4, <f8, <f4.
std::vector<unsigned char> encode_npy(const HitMaps& maps, const std::string& pass);

// One scan-line OpenEXR file (ZIP compressed) with a channel per pass component:
// t, distance (FLOAT: OpenEXR has no 64-bit floats, so t is rounded to float32),
// object, primitive (UINT holding the int32 bits: a miss, -1, reads 4294967295),
// position.X/Y/Z and normal_vector.X/Y/Z (FLOAT). Only the passes asked for.
std::vector<unsigned char> encode_exr(const HitMaps& maps, const HitPasses& passes);

// Adds the files of the passes asked for to the group: DIR/<pass>.npy for each pass,
// or the one file DIR/hits.exr.
void add_hit_data_files(AtomicFileGroup& group, const std::filesystem::path& folder, const HitMaps& maps,
                        const HitPasses& passes, HitDataFormat format);

}  // namespace raycast
