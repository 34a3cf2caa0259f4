# papilio: the two commands of the README.
#   make run    install what is missing, build, and fly the default simulated monarch
#   make test   install what is missing, build, and run the whole test suite three times: Release,
#               ASan+UBSan, and the arm64 cross build under qemu-aarch64 (each alone: make
#               test-release, test-asan, test-arm64)
#   make package  the .deb for amd64 and arm64 (build/ and build-arm64/)

SHELL := /bin/bash
.DEFAULT_GOAL := run
JOBS ?= $(shell nproc)
RUN_ARGS ?= --duration 20 --trace build/flight.csv --plot build/flight.svg

.PHONY: run test deps build build-asan test-release test-asan bench clean deps-arm64 build-arm64 test-arm64 package

deps:
	@scripts/install-deps.sh

build: deps
	cmake --preset release
	cmake --build --preset release -j $(JOBS)

build-asan: deps
	cmake --preset asan
	cmake --build --preset asan -j $(JOBS)

run: build
	build/bin/papilio run $(RUN_ARGS)

test-release: build
	ctest --preset release

test-asan: build-asan
	ctest --preset asan

# arm64 (Raspberry Pi OS bookworm): Debian's cross compiler, the tests under qemu-aarch64.
deps-arm64:
	@scripts/install-deps.sh arm64

build-arm64: deps-arm64
	cmake --preset arm64
	cmake --build --preset arm64 -j $(JOBS)

# Under qemu the long simulations fly a share of their time (tests/support/slow_builds.hpp).
test-arm64: build-arm64
	ctest --preset arm64

package: build build-arm64
	cmake --build --preset release --target package
	cmake --build --preset arm64 --target package

test: test-release test-asan test-arm64

bench: build
	build/bin/flight_bench
	build/bin/control_bench
	build/bin/modbus_bench
	benchmarks/latency_vs_cyclictest.sh 10 build/bin/papilio

clean:
	rm -rf build build-asan build-arm64
