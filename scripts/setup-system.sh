#!/usr/bin/env bash
# Installs the system packages coactive needs when they are missing:
#  - Mesa lavapipe >= 24.3 (software Vulkan) so SAPIEN can render without a GPU;
#  - Debian's Chromium for the browser end-to-end tests;
#  - strace, with which the network test sees every connect() coactive's processes make.
# Idempotent: on a set-up machine it checks and returns quickly, changing nothing.
set -euo pipefail

need_vulkan=0
need_chromium=0
need_strace=0
stamp_dir="${COACTIVE_STAMP_DIR:-/var/lib/coactive}"

mesa_ok() {
  # lavapipe from Mesa >= 24.3 provides VK_KHR_external_semaphore_fd, which SAPIEN needs.
  local v
  v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)
  [ -n "$v" ] && dpkg --compare-versions "$v" ge 24.3
}

if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
  : # a real GPU renders through its own Vulkan driver
elif ! mesa_ok; then
  need_vulkan=1
fi
[ -x /usr/bin/chromium ] || need_chromium=1
if [ "${COACTIVE_SKIP_CHROMIUM:-0}" = 1 ]; then need_chromium=0; fi
command -v strace >/dev/null 2>&1 || need_strace=1

if [ "$need_vulkan" = 0 ] && [ "$need_chromium" = 0 ] && [ "$need_strace" = 0 ]; then
  exit 0
fi

if [ ! -f /etc/debian_version ] || [ "$(id -u)" != 0 ]; then
  echo "coactive: system packages are missing and this is not root on Debian." >&2
  [ "$need_vulkan" = 1 ] && cat >&2 <<'MSG'
  SAPIEN needs a Vulkan device. Without a GPU, install Mesa lavapipe >= 24.3, for example on
  Debian 12 as root:
    echo 'deb http://deb.debian.org/debian bookworm-backports main' > /etc/apt/sources.list.d/backports.list
    apt-get update && apt-get install -y -t bookworm-backports mesa-vulkan-drivers libvulkan1
MSG
  [ "$need_chromium" = 1 ] && echo "  The browser tests need Chromium at /usr/bin/chromium (Debian: apt-get install -y chromium)." >&2
  [ "$need_strace" = 1 ] && echo "  The network test needs strace (Debian: apt-get install -y strace)." >&2
  exit 1
fi

export DEBIAN_FRONTEND=noninteractive
codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-bookworm}")
if [ "$need_vulkan" = 1 ] && [ "$codename" = bookworm ]; then
  if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
    cat > /etc/apt/sources.list.d/coactive-backports.sources <<SRC
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
  fi
fi
echo "coactive: installing system packages (software Vulkan: $need_vulkan, chromium: $need_chromium, strace: $need_strace)" >&2
apt-get update -qq
pkgs=()
if [ "$need_vulkan" = 1 ]; then
  if [ "$codename" = bookworm ]; then
    apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >/dev/null
  else
    apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
  fi
fi
[ "$need_chromium" = 1 ] && pkgs+=(chromium)
[ "$need_strace" = 1 ] && pkgs+=(strace)
if [ ${#pkgs[@]} -gt 0 ]; then apt-get install -y -qq "${pkgs[@]}" >/dev/null; fi
mesa_ok || { echo "coactive: Mesa is still older than 24.3 after install" >&2; exit 1; }
