#!/usr/bin/env bash
# The Debian packages some tests need, installed where they can be (root with apt-get):
#   iproute2  `ip netns` and veth: the two-host tests (test/two_hosts.py)
#   nftables  random packet loss on the link between them (`numgen random`)
#   gcc-avr, avr-libc               the reference firmware (firmware/, `make firmware`)
#   simavr, libsimavr-dev, libelf-dev, pkg-config   its harness on the simulated ATmega328P
#   nodejs, npm     the live view's test with the official Foxglove client (test/live_client/)
#   g++             an arm's compiled control period (fjedr_ros/core/native, test_native.py)
# Elsewhere it says what is missing; those tests then skip, saying why.
set -u
missing=()
command -v ip >/dev/null 2>&1 || missing+=(iproute2)
command -v nft >/dev/null 2>&1 || missing+=(nftables)
command -v avr-gcc >/dev/null 2>&1 || missing+=(gcc-avr)
[ -f /usr/lib/avr/include/avr/io.h ] || missing+=(avr-libc)
[ -f /usr/include/simavr/sim_avr.h ] || missing+=(libsimavr-dev simavr)
[ -f /usr/include/libelf.h ] || [ -f /usr/include/libelf/libelf.h ] || missing+=(libelf-dev)
command -v pkg-config >/dev/null 2>&1 || missing+=(pkg-config)
command -v node >/dev/null 2>&1 || missing+=(nodejs)
command -v npm >/dev/null 2>&1 || missing+=(npm)
command -v g++ >/dev/null 2>&1 || missing+=(g++)
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "system_packages: installing ${missing[*]} (Debian)"
    export DEBIAN_FRONTEND=noninteractive
    if apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null 2>&1 ||
       { apt-get update -qq >/dev/null 2>&1 &&
         apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null 2>&1; }; then
        exit 0
    fi
    echo "system_packages: could not install ${missing[*]}; the tests that need them skip"
else
    echo "system_packages: ${missing[*]} not installed (needs root and apt-get);" \
         "the tests that need them skip"
fi
exit 0
