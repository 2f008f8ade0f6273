"""StellarNet USB protocol, pure: request codes, EEPROM parsing, timing and spectrum coding.

No USB I/O here (see :mod:`.usb`), so every byte layout is testable on its own.

The spectrometer is a Cypress EZ-USB (FX2) that enumerates as 04B4:8613 until its firmware
is loaded (vendor request 0xA0 writing RAM; CPUCS at 0xE600 holds the CPU in reset), then
re-enumerates as 0BD7:A012. Vendor requests on endpoint 0:

- 0xB6 (out) ``[0, address, 0]`` selects a 32-byte EEPROM block; 0xB5 (in, 33 bytes) returns
  it with an echo byte first.
- 0xB4 (out) ``[msb, lsb, 1 << (x_timing + 1), 0x1F]`` sets the integration time (ms).
- 0xB2 (out, no data) starts one integration; 0xB3 (in, 2 bytes): byte 1 non-zero = ready.
- The scan is then read from bulk endpoint 0x88: ``n_pixels`` little-endian uint16. Both
  public drivers wait about 3 ms after "ready" before reading: at once "occasionally results
  in a right-shifted spectrum" (:data:`READY_SETTLE_S`).
- 0xB7 (out, 4 bytes) sets FIFO flags; devices with a large FIFO (feature ``f2`` in the id
  string) get ``[3, 128, 0, 0]`` (FIFO size, frames) and ``[2, 0xF8, 0, 0]`` (program the
  FIFO) in public code (:func:`fifo_setup_payloads`).

EEPROM: the device id string ("BLUE-Wave #12345", often with feature codes after the serial:
"BLACK CXR-SR 50#21032432f2g1" is serial 21032432 with f2 = large FIFO and g1 = gain table
entry 1) at 0x20; wavelength coefficients c1..c4
as ASCII numbers at 0x80/0xA0/0xC0/0xE0 (the last byte of the 0x80 block is the detector
type digit); ``lambda(p) = c3 + c1 p/2 + c2 p^2/4 + c4 p^3/8`` nm.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

__all__ = [
    "VENDOR_ID",
    "PRODUCT_ID",
    "CYPRESS_VENDOR_ID",
    "CYPRESS_PRODUCT_ID",
    "CTRL_OUT",
    "CTRL_IN",
    "REQ_FIRMWARE",
    "REQ_START",
    "REQ_READY",
    "REQ_TIMING",
    "REQ_EEPROM_DATA",
    "REQ_EEPROM_SELECT",
    "CPUCS",
    "SPECTRUM_ENDPOINT",
    "EEPROM_BLOCK",
    "DEVICE_ID_ADDR",
    "COEFF_ADDRS",
    "DETECTOR_PIXELS",
    "INTEGRATION_MIN_MS",
    "INTEGRATION_MAX_MS",
    "X_TIMING_VALUES",
    "EepromInfo",
    "eeprom_select_payload",
    "parse_eeprom_block",
    "parse_device_id",
    "parse_device_features",
    "fifo_setup_payloads",
    "parse_coefficient",
    "detector_pixels",
    "parse_eeprom",
    "wavelengths",
    "coefficients_from_polynomial",
    "nominal_wavelengths",
    "encode_timing",
    "decode_timing",
    "is_ready",
    "decode_spectrum",
    "encode_spectrum",
    "parse_intel_hex",
]

VENDOR_ID = 0x0BD7
PRODUCT_ID = 0xA012
#: The unprogrammed EZ-USB chip (firmware not loaded yet).
CYPRESS_VENDOR_ID = 0x04B4
CYPRESS_PRODUCT_ID = 0x8613

#: bmRequestType of vendor requests to / from the device.
CTRL_OUT = 0x40
CTRL_IN = 0xC0

REQ_FIRMWARE = 0xA0
REQ_START = 0xB2
REQ_READY = 0xB3
REQ_TIMING = 0xB4
REQ_EEPROM_DATA = 0xB5
REQ_EEPROM_SELECT = 0xB6
REQ_FIFO = 0xB7
#: Pause between the "ready" answer and the bulk read (s).
READY_SETTLE_S = 0.003
#: FX2 CPU control/status register: write 1 to hold the CPU in reset, 0 to run.
CPUCS = 0xE600
SPECTRUM_ENDPOINT = 0x88

EEPROM_BLOCK = 32
DEVICE_ID_ADDR = 0x20
#: Addresses of c1, c2, c3, c4.
COEFF_ADDRS = (0x80, 0xA0, 0xC0, 0xE0)
#: Detector type digit (last byte of the c1 block) -> number of pixels.
DETECTOR_PIXELS = {1: 2048, 2: 1024, 3: 2048, 4: 1024, 5: 512, 6: 1024}

INTEGRATION_MIN_MS = 2
INTEGRATION_MAX_MS = 65535
X_TIMING_VALUES = (1, 2, 3)

_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


@dataclass(frozen=True)
class EepromInfo:
    """What the EEPROM tells: ``model`` and ``serial`` from the id string, ``coefficients``
    (c1, c2, c3, c4) and ``n_pixels`` from the detector type."""

    model: str
    serial: str
    coefficients: tuple[float, float, float, float]
    n_pixels: int
    features: str = ""  # the id string's codes after the serial, e.g. "f2g1"

    @property
    def large_fifo(self) -> bool:
        """True for a device with the large FIFO (feature ``f2``), which needs 0xB7 setup."""
        return re.search(r"f2", self.features, flags=re.IGNORECASE) is not None


def eeprom_select_payload(address: int) -> bytes:
    """Data of the 0xB6 request that selects the 32-byte block at ``address``."""
    if address not in range(0, 0x100, EEPROM_BLOCK):
        raise ValueError(f"EEPROM address must be a multiple of 0x20 below 0x100, not {address:#x}")
    return bytes([0, address, 0])


def parse_eeprom_block(reply: bytes) -> bytes:
    """The 32 data bytes of a 0xB5 reply (its first byte echoes the request)."""
    reply = bytes(reply)
    if len(reply) < EEPROM_BLOCK + 1:
        raise ValueError(f"EEPROM reply of {len(reply)} bytes, expected {EEPROM_BLOCK + 1}")
    return reply[1 : EEPROM_BLOCK + 1]


def _text(block: bytes) -> str:
    return bytes(block).split(b"\x00", 1)[0].decode("ascii", "replace").strip()


def _split_id(block: bytes) -> tuple[str, str, str]:
    text = _text(block).replace("\xff", "").strip()
    model, sep, rest = text.partition("#")
    if not sep:
        return text, "", ""
    words = rest.strip().split()
    m = re.match(r"(\d+)(.*)", words[0]) if words else None
    if m is None:
        return model.strip(), words[0] if words else "", ""
    return model.strip(), m.group(1), m.group(2)


def parse_device_id(block: bytes) -> tuple[str, str]:
    """``(model, serial)`` from the id block: ``"BLUE-Wave #12345"`` -> ("BLUE-Wave", "12345");
    the serial is the digits after ``#`` only: ``"#21032432f2g1"`` -> "21032432".

    A block without ``#`` gives the whole text as model and "" as serial.
    """
    model, serial, _ = _split_id(block)
    return model, serial


def parse_device_features(block: bytes) -> str:
    """The feature codes after the serial in the id block (``"f2g1"``; "" if none)."""
    return _split_id(block)[2]


def fifo_setup_payloads() -> list[bytes]:
    """Data of the two 0xB7 requests that set up a large-FIFO device, in order."""
    return [bytes([3, 128, 0, 0]), bytes([2, 0xF8, 0, 0])]


def parse_coefficient(block: bytes) -> float:
    """The ASCII number at the start of a coefficient block; ValueError if there is none."""
    text = _text(block)
    m = _NUMBER.match(text)
    if not m:
        raise ValueError(f"no number in EEPROM coefficient block {text!r}")
    return float(m.group(0))


def detector_pixels(c1_block: bytes) -> int:
    """Pixels of the detector named by the type digit in the last byte of the c1 block
    (2048 when the digit is missing or unknown: the BLUE-Wave CCD)."""
    digit = bytes(c1_block)[EEPROM_BLOCK - 1] - ord("0")
    return DETECTOR_PIXELS.get(digit, 2048)


def parse_eeprom(blocks: dict[int, bytes]) -> EepromInfo:
    """Parse the id and coefficient blocks, ``{address: 32 bytes}``. ValueError when a
    coefficient is unreadable (the device was never calibrated)."""
    model, serial = parse_device_id(blocks[DEVICE_ID_ADDR])
    coeffs = tuple(parse_coefficient(blocks[a]) for a in COEFF_ADDRS)
    return EepromInfo(
        model=model or "StellarNet",
        serial=serial,
        features=parse_device_features(blocks[DEVICE_ID_ADDR]),
        coefficients=coeffs,  # type: ignore[arg-type]
        n_pixels=detector_pixels(blocks[COEFF_ADDRS[0]]),
    )


def wavelengths(coefficients, n_pixels: int = 2048) -> np.ndarray:
    """Wavelength (nm) of each pixel, (n_pixels,) float64:
    ``c3 + c1 p/2 + c2 p^2/4 + c4 p^3/8``."""
    c1, c2, c3, c4 = (float(c) for c in coefficients)
    p = np.arange(n_pixels, dtype=np.float64)
    return c3 + c1 * p / 2.0 + c2 * p**2 / 4.0 + c4 * p**3 / 8.0


def nominal_wavelengths(n_pixels: int = 2048) -> np.ndarray:
    """The BLUE-Wave axis of reference/hardware.md (338.35 + 0.34120505 p + 3.1205e-5 p^2),
    used until a device's own EEPROM calibration has been read."""
    return wavelengths(coefficients_from_polynomial(338.35, 0.34120505, 3.1205e-5), n_pixels)


def coefficients_from_polynomial(
    a0: float, a1: float, a2: float = 0.0, a3: float = 0.0
) -> tuple[float, float, float, float]:
    """EEPROM (c1, c2, c3, c4) of the fit ``lambda(p) = a0 + a1 p + a2 p^2 + a3 p^3``."""
    return (2.0 * a1, 4.0 * a2, float(a0), 8.0 * a3)


def encode_timing(integration_ms: int, x_timing: int = 3) -> bytes:
    """Data of the 0xB4 request: integration time big-endian, the x_timing bit, 0x1F.

    Raises ValueError for an integration time outside 2-65535 ms or x_timing outside 1-3.
    """
    t = int(integration_ms)
    if t != integration_ms or not INTEGRATION_MIN_MS <= t <= INTEGRATION_MAX_MS:
        raise ValueError(
            f"integration time must be a whole number of ms in "
            f"{INTEGRATION_MIN_MS}-{INTEGRATION_MAX_MS}, not {integration_ms!r}"
        )
    if x_timing not in X_TIMING_VALUES:
        raise ValueError(f"x_timing must be 1, 2 or 3, not {x_timing!r}")
    return bytes([t >> 8, t & 0xFF, 1 << (x_timing + 1), 0x1F if t > 1 else 0x0F])


def decode_timing(data: bytes) -> tuple[int, int]:
    """Inverse of :func:`encode_timing`: ``(integration_ms, x_timing)``."""
    data = bytes(data)
    if len(data) != 4:
        raise ValueError(f"timing request of {len(data)} bytes, expected 4")
    xt = data[2].bit_length() - 2
    return (data[0] << 8) | data[1], xt


def is_ready(reply: bytes) -> bool:
    """True when a 0xB3 reply says the scan is ready (byte 1 non-zero)."""
    reply = bytes(reply)
    return len(reply) >= 2 and reply[1] != 0


def decode_spectrum(data: bytes, n_pixels: int = 2048) -> np.ndarray:
    """Counts of one scan, (n_pixels,) float64, from ``2 n_pixels`` little-endian bytes."""
    data = bytes(data)
    if len(data) < 2 * n_pixels:
        raise ValueError(f"short spectrum: {len(data)} bytes of {2 * n_pixels}")
    return np.frombuffer(data, dtype="<u2", count=n_pixels).astype(np.float64)


def encode_spectrum(counts) -> bytes:
    """Bytes of a scan as the device sends them (for emulators and tests)."""
    arr = np.asarray(counts)
    if arr.min(initial=0) < 0 or arr.max(initial=0) > 65535:
        raise ValueError("counts must be within 0-65535")
    return np.round(arr).astype("<u2").tobytes()


def parse_intel_hex(text: str) -> list[tuple[int, bytes]]:
    """Data records of an Intel HEX firmware file: ``[(address, bytes), ...]``.

    Checks each record's checksum; raises ValueError naming the line for a bad one.
    """
    records: list[tuple[int, bytes]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        try:
            if not line.startswith(":"):
                raise ValueError("does not start with ':'")
            raw = bytes.fromhex(line[1:])
            count, addr, rtype = raw[0], (raw[1] << 8) | raw[2], raw[3]
            if len(raw) != count + 5:
                raise ValueError("length does not match its byte count")
            if sum(raw) & 0xFF:
                raise ValueError("bad checksum")
        except (ValueError, IndexError) as err:
            raise ValueError(f"firmware line {lineno}: {err}") from None
        if rtype == 0x00:
            records.append((addr, raw[4 : 4 + count]))
        elif rtype == 0x01:
            break
    return records
