# The two commands of the README. Both install missing Debian packages first.
BUILD ?= build
JOBS ?= $(shell nproc)
PREFIX ?= /usr/local

.PHONY: all deps build demo test bench install clean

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

# The CLI, headers, libbasrelief.so, the CMake package and basrelief.pc under $(PREFIX).
install: build
	@cmake --install $(BUILD) --prefix $(PREFIX)
	@if [ "$$(id -u)" -eq 0 ] && command -v ldconfig >/dev/null; then ldconfig; fi

clean:
	rm -rf $(BUILD) demo
