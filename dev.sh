#!/usr/bin/env bash
# ROVIS developer entry point. On a fresh Debian machine with a Rust toolchain:
#   ./dev.sh run     start rovisd on the embedded default (a synthetic stereo camera)
#   ./dev.sh test    run the whole test suite (format, lints, unit, end-to-end, benchmark smoke)
#   ./dev.sh bench   run the criterion benchmarks and print the comparison summary
# Each installs the Debian packages it needs when they are missing.
set -euo pipefail
cd "$(dirname "$0")"

# Debian packages the build needs: OpenCV 4.6 headers and libraries, libclang for the opencv
# crate's binding generator, protoc for the contract and libprotobuf-dev for the well-known
# types it imports (google/protobuf/timestamp.proto; protobuf-compiler only recommends it, and
# --no-install-recommends leaves it out). Debian's protoc was kept over a pure-Rust compiler
# (protox): it is the reference implementation, and the two packages are all it takes.
# tests/e2e/setup.rs checks that every system file the build and tests read belongs to
# one of these lists, so a package installed by hand cannot hide a missing line here.
# libaravis-dev: Aravis 0.8, through which rovisd reads GenICam (GigE Vision, USB3 Vision) cameras.
PACKAGES=(libopencv-dev clang libclang-dev protobuf-compiler libprotobuf-dev pkg-config libaravis-dev)
# The web HMI's browser tests: headless Chromium, a font for its text, Node.js for playwright-core.
BROWSER_PACKAGES=(chromium fonts-dejavu-core nodejs)
# The cell's other systems, as the end-to-end tests meet them: a real MQTT broker (mosquitto)
# and a foreign subscriber (mosquitto_sub from mosquitto-clients); Debian's python3 with venv
# for the Python client package (clients/python), whose own dependencies come from PyPI; curl,
# the HTTP client the role tests call rovisd with.
# the cell's camera as the tests meet it: Aravis's GigE Vision emulator (arv-fake-gv-camera-0.8,
# real GVCP/GVSP on a UDP socket) and its receiver arv-camera-test-0.8, from aravis-tools.
INTEGRATION_PACKAGES=(mosquitto mosquitto-clients python3-venv curl aravis-tools)
# Debian's nodejs ships npm separately; NodeSource's nodejs (as on the development machines)
# includes it, and Debian's npm would conflict with it, so it is installed only when missing.
NPM_PACKAGES=(npm)

install_packages() {
  local missing=()
  for package in "$@"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "dev.sh: installing ${missing[*]}" >&2
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "dev.sh: need root or sudo to install ${missing[*]}" >&2; exit 1; }
    sudo="sudo"
  fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

require_cargo_tool() {
  cargo "$1" --version >/dev/null 2>&1 || {
    echo "dev.sh: 'cargo $1' is missing; install it with: rustup component add $2" >&2
    exit 1
  }
}

# Builds every target of the workspace, the binaries included. Cargo picks dependency features
# by the packages it builds, so `cargo build -p rovis-service` would resolve other features than
# the tests do and compile ~75 crates (the opencv crate among them) a second time. Building the
# whole workspace gives rovisd and rovis the very feature set of `cargo test --workspace`, so
# one build serves running, the end-to-end tests (which start these binaries) and the browser
# tests.
build_workspace() {
  cargo build --quiet --workspace --all-targets
}

# Builds the Python client (its gRPC stubs generated from proto/ by grpcio-tools) into a venv
# with asyncua, the foreign OPC UA client, and runs both suites against target/debug/rovisd,
# built before: the client's own tests (clients/python/tests) and the OPC UA server's
# (tests/opcua, which also uses the client to compare with gRPC).
python_tests() {
  local target="${CARGO_TARGET_DIR:-target}"
  case "$target" in /*) ;; *) target="$PWD/$target" ;; esac
  local venv="$target/python-tests"
  [ -x "$venv/bin/python" ] || /usr/bin/python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check "./clients/python[test]" -r tests/opcua/requirements.txt
  # The same version again: reinstall so that the stubs follow a changed contract.
  "$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps ./clients/python
  ROVISD="$target/debug/rovisd" "$venv/bin/python" -m pytest -q -p no:cacheprovider clients/python/tests
  ROVISD="$target/debug/rovisd" "$venv/bin/python" -m pytest -q -p no:cacheprovider tests/opcua
}

command="${1:-}"
shift || true
case "$command" in
  run)
    install_packages "${PACKAGES[@]}"
    build_workspace
    exec "${CARGO_TARGET_DIR:-target}/debug/rovisd" "$@"
    ;;
  test)
    install_packages "${PACKAGES[@]}" "${BROWSER_PACKAGES[@]}" "${INTEGRATION_PACKAGES[@]}"
    command -v npm >/dev/null || install_packages "${NPM_PACKAGES[@]}"
    require_cargo_tool fmt rustfmt
    require_cargo_tool clippy clippy
    echo "== cargo fmt --check" >&2
    cargo fmt --all -- --check
    echo "== cargo clippy" >&2
    cargo clippy --workspace --all-targets --quiet -- -D warnings
    echo "== cargo clippy without the simulator (a rovisd for real cameras only: --no-default-features)" >&2
    cargo clippy -p rovis-service --no-default-features --all-targets --quiet -- -D warnings
    echo "== cargo build (rovisd and rovis, with the tests' feature set)" >&2
    build_workspace
    echo "== cargo test" >&2
    cargo test --workspace --all-targets "$@"
    cargo test --workspace --doc
    echo "== Python client and OPC UA (clients/python, tests/opcua with asyncua; a venv, against target/debug/rovisd)" >&2
    python_tests
    echo "== browser tests (tests/browser, headless Chromium; screenshots in tests/artifacts/browser)" >&2
    # The browser tests start target/debug/rovisd, built above.
    (cd tests/browser && npm ci --no-audit --no-fund --loglevel=error && npm test)
    ;;
  bench)
    # aravis-tools: the GenICam benchmark streams from Aravis's emulator to arv-camera-test-0.8.
    install_packages "${PACKAGES[@]}" aravis-tools
    cargo bench -p rovis-vision -p rovis-sim -p rovis-service -p rovis-e2e "$@"
    ;;
  *)
    sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac
