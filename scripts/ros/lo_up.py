"""Bring the loopback interface up with multicast on (what `ip link set lo up; ip link set lo
multicast on` does), for a fresh network namespace on a machine without iproute2. Then check
that loopback is the only interface. Exit non-zero on any failure."""

import fcntl
import socket
import struct
import sys

SIOCGIFFLAGS = 0x8913
SIOCSIFFLAGS = 0x8914
IFF_UP = 0x1
IFF_MULTICAST = 0x1000


def main() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    req = struct.pack("16sH", b"lo", 0)
    flags = struct.unpack("16sH", fcntl.ioctl(s, SIOCGIFFLAGS, req))[1]
    flags |= IFF_UP | IFF_MULTICAST
    fcntl.ioctl(s, SIOCSIFFLAGS, struct.pack("16sH", b"lo", flags))
    others = [name for _, name in socket.if_nameindex() if name != "lo"]
    if others:
        print(f"lo_up.py: the namespace has other interfaces: {others}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
