#!/usr/bin/env bash
# Installs the Debian packages the sanitizer and fuzz runs need on top of scripts/install-deps.sh
# (.ci/run calls it): clang with libFuzzer and its sanitizer runtimes, clang's OpenMP, valgrind.
# Safe to run again: it only calls apt-get when a package is not installed.
set -euo pipefail

packages=(
  clang            # libFuzzer harnesses (tests/fuzz), -DBASRELIEF_FUZZ=ON
  libclang-rt-dev  # libFuzzer and the ASan/UBSan runtimes for clang
  libomp-dev       # OpenMP for clang (the library uses it)
  valgrind         # make valgrind: the end-to-end CLI tests under memcheck
)

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$p")
done
[[ ${#missing[@]} -eq 0 ]] && exit 0

echo "install-dev-deps: installing ${missing[*]}" >&2
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null; then sudo_cmd=(sudo); else
    echo "install-dev-deps: missing packages (${missing[*]}) and not root; install them with apt-get" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
