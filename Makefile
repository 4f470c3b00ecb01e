# Convenience entry points; each installs missing Debian packages first, then uses the CMake presets.
PRESET ?= release
BUILD := build/$(PRESET)

.PHONY: deps build render test asan fuzz clean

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
