# Convenience entry points; each installs missing Debian packages first, then uses the CMake presets.
PRESET ?= release
BUILD := build/$(PRESET)

.PHONY: deps build render test clean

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

clean:
	rm -rf build out
