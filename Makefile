# The two commands of the README. Both install missing Debian packages first.
BUILD ?= build
JOBS ?= $(shell nproc)
PREFIX ?= /usr/local

.PHONY: all deps build demo test bench paper install clean methods scale

all: build

deps:
	@bash scripts/install-deps.sh

build: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	@cmake --build $(BUILD) -j$(JOBS)

demo: build
	@mkdir -p demo
	$(BUILD)/basrelief relief examples/medallion.png -o demo/medallion.stl \
	  --width-mm 80 --height 4 --solid --base 2 \
	  --heightmap demo/medallion-heightmap.png --preview demo/medallion-preview.png \
	  --report demo/medallion-report.json
	@echo "demo: wrote demo/medallion.stl (printable solid, 80 mm wide), demo/medallion-heightmap.png, demo/medallion-preview.png, demo/medallion-report.json"

test: build
	@cd $(BUILD) && ctest --output-on-failure -j2

bench: build
	@$(BUILD)/bench/bench_full
	@echo
	@$(BUILD)/bench/bench_adaptive
	@echo
	@$(BUILD)/bench/bench_render
	@echo
	@$(BUILD)/bench/bench_error --plot $(BUILD)/bench_error.svg
	@echo
	@$(BUILD)/bench/bench_direct

# How the command scales with the image, 1024-8192 px, against numpy's FFT integration (about
# 10 minutes; needs the shared data). SIZES=1024,2048 to run part of it.
SIZES ?= 1024,2048,4096,8192
scale: build
	@$(BUILD)/bench/bench_scale --sizes $(SIZES)

# Every method (paper, direct, weyrich2007, sun2009) on every shared model, pictures side by side.
methods: build
	@bash scripts/methods.sh methods

# The paper's Section 5 measured on the shared models (bench/paper/): OUT=folder (default
# paper-report/), ONLY=section[,section] (levels, style, triangulation, outline, methods) to run part of it.
OUT ?= paper-report
ONLY ?=
paper: build
	@$(BUILD)/bench/paper/basrelief_paper --out $(OUT) $(if $(ONLY),--only $(ONLY)) \
	  --invoked-as "make paper$(if $(filter command line,$(origin OUT)), OUT=$(OUT))$(if $(ONLY), ONLY=$(ONLY))"

# The CLI, headers, libbasrelief.so, the CMake package and basrelief.pc under $(PREFIX).
install: build
	@cmake --install $(BUILD) --prefix $(PREFIX)
	@if [ "$$(id -u)" -eq 0 ] && command -v ldconfig >/dev/null; then ldconfig; fi

clean:
	rm -rf $(BUILD) demo paper-report methods

# AddressSanitizer + UndefinedBehaviorSanitizer build of everything, then the whole suite; the
# first error stops the test that hit it. The install test is left to `make test`: it builds a consumer without the sanitizers against the
# instrumented library, which cannot load (the ASan runtime must come first).
SANITIZE_BUILD ?= build-sanitize
# gcc's "undefined" leaves out float-cast-overflow (a double too large for the integer it is cast
# to), the kind of bug hostile numbers in files cause.
SANITIZE_FLAGS := -fsanitize=address,undefined,float-cast-overflow -fno-omit-frame-pointer \
  -fno-sanitize-recover=all
.PHONY: sanitize
sanitize: deps
	@cmake -S . -B $(SANITIZE_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBASRELIEF_BENCH=OFF \
	  -DBASRELIEF_PYTHON=OFF -DBASRELIEF_DEFER_LIBRARIES=OFF \
	  -DCMAKE_CXX_FLAGS="$(SANITIZE_FLAGS)" \
	  -DCMAKE_CXX_COMPILER_LAUNCHER=$(shell command -v ccache) >/dev/null
	@cmake --build $(SANITIZE_BUILD) -j$(JOBS)
	@cd $(SANITIZE_BUILD) && \
	  ASAN_OPTIONS=halt_on_error=1:abort_on_error=0:detect_leaks=1:strict_string_checks=1 \
	  UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	  ctest --output-on-failure -j2 -LE install

# The end-to-end CLI tests with every run of the command under valgrind's memcheck (the release
# build as `make test` makes it): an invalid read or write, a use of an uninitialised value or a
# definite leak makes the run exit 99, which fails its test. About 40 times slower than the tests.
VALGRIND := valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite \
  --show-possibly-lost=no --suppressions=$(CURDIR)/tests/valgrind.supp
.PHONY: valgrind
valgrind: build
	@cd $(BUILD) && BASRELIEF_TEST_CLI_WRAPPER="$(VALGRIND)" \
	  ctest --output-on-failure -j$(JOBS) -R '^Cli(Outputs|Compare)?\.' --timeout 3000
