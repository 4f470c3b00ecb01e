# Convenience entry points; each installs missing Debian packages first, then uses the CMake presets.
PRESET ?= release
BUILD := build/$(PRESET)

.PHONY: deps build render test bench asan fuzz clean

deps:
	scripts/install-deps

build: deps
	cmake --preset $(PRESET) >/dev/null
	cmake --build --preset $(PRESET)

# Renders the default scene into out/ (id.png, depth.png, normal.png).
render: build
	$(BUILD)/raycast render -o out --stats

# Runs every test.
test: build
	ctest --preset $(PRESET)

# The benchmark: generated scenes at 1920x1080, raycast against Embree 3 (a table and a JSON file).
bench: build
	$(BUILD)/raycast_bench --json $(BUILD)/raycast_bench.json

# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer.
asan: deps
	cmake --preset asan >/dev/null
	cmake --build --preset asan
	ctest --preset asan

# Every libFuzzer target for FUZZ_SECONDS each (clang, ASan + UBSan).
FUZZ_SECONDS ?= 60
fuzz: deps
	scripts/fuzz $(FUZZ_SECONDS)

clean:
	rm -rf build out
