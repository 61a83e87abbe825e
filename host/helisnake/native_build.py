"""Build helisnake._native: the firmware's portable core (firmware/core/*.c)
compiled for this machine with cffi in API mode, so the tests run the very C
code that goes onto the ATmega128.

    python -m helisnake.native_build      (what `make native` runs)

The generated protocol header is turned into cdef text mechanically; the
core's own declarations are listed here, with `...;` where cffi should take
the layout from the compiler.
"""
from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "firmware" / "core"
BUILD = ROOT / "build" / "native"
PACKAGE = Path(__file__).resolve().parent

CORE_CDEF = """
uint16_t hs_crc16_update(uint16_t crc, uint8_t byte);
uint16_t hs_crc16(const uint8_t *data, uint16_t len);

typedef struct {
    uint32_t ok; uint32_t crc_errors; uint32_t framing_errors; uint32_t overruns; uint32_t lost;
} hs_frame_counters_t;
typedef struct { uint8_t raw[...]; uint8_t frame_len; hs_frame_counters_t count; ...; } hs_frame_decoder_t;
void hs_frame_decoder_init(hs_frame_decoder_t *d);
bool hs_frame_rx(hs_frame_decoder_t *d, uint8_t byte);
uint8_t hs_frame_rx_buf(hs_frame_decoder_t *d, const uint8_t *bytes, uint8_t n, bool *good);
uint8_t hs_frame_seq(const hs_frame_decoder_t *d);
uint8_t hs_frame_msg_id(const hs_frame_decoder_t *d);
const uint8_t *hs_frame_payload(const hs_frame_decoder_t *d);
uint8_t hs_frame_payload_len(const hs_frame_decoder_t *d);
uint8_t hs_frame_encode(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                        uint8_t *out, uint8_t max);

#define HS_DXL_STATUS_MAX ...
uint8_t hs_dxl_instruction(uint8_t *out, uint8_t max, uint8_t id, uint8_t ins,
                           const uint8_t *params, uint8_t n);
uint8_t hs_dxl_ping(uint8_t *out, uint8_t max, uint8_t id);
uint8_t hs_dxl_read(uint8_t *out, uint8_t max, uint8_t id, uint8_t addr, uint8_t len);
uint8_t hs_dxl_write(uint8_t *out, uint8_t max, uint8_t id, uint8_t addr,
                     const uint8_t *data, uint8_t n);
typedef struct { ...; } hs_dxl_sync_t;
void hs_dxl_sync_begin(hs_dxl_sync_t *s, uint8_t *out, uint8_t max, uint8_t addr, uint8_t data_len);
void hs_dxl_sync_add(hs_dxl_sync_t *s, uint8_t id, const uint8_t *data);
uint8_t hs_dxl_sync_end(hs_dxl_sync_t *s);
typedef enum { HS_DXL_MORE, HS_DXL_STATUS_OK, HS_DXL_STATUS_BAD_CHECKSUM } hs_dxl_result_t;
typedef struct { uint8_t pkt[...]; ...; } hs_dxl_parser_t;
void hs_dxl_parser_reset(hs_dxl_parser_t *p);
hs_dxl_result_t hs_dxl_parser_rx(hs_dxl_parser_t *p, uint8_t byte);
uint8_t hs_dxl_status_id(const hs_dxl_parser_t *p);
uint8_t hs_dxl_status_error(const hs_dxl_parser_t *p);
const uint8_t *hs_dxl_status_params(const hs_dxl_parser_t *p);
uint8_t hs_dxl_status_n_params(const hs_dxl_parser_t *p);
uint8_t hs_dxl_status_len(const hs_dxl_parser_t *p);

typedef struct { uint16_t timeout_ms; uint16_t quiet_ms; bool armed; } hs_watchdog_t;
void hs_watchdog_init(hs_watchdog_t *w, uint16_t timeout_ms);
void hs_watchdog_feed(hs_watchdog_t *w);
bool hs_watchdog_tick(hs_watchdog_t *w, uint16_t elapsed_ms);

typedef struct {
    const uint8_t *bytes; uint8_t len; uint8_t baud; bool expect_reply; uint16_t reply_timeout_us;
} hs_bus_xfer_t;
typedef struct {
    uint8_t bus_baud; uint16_t watchdog_ms; uint32_t telemetry_mask; uint16_t telemetry_period_ms;
    uint16_t joint_speed; uint8_t n_joints; uint8_t n_wheels; uint8_t ids[...];
    uint16_t return_delay_us;
} hs_config_t;
typedef struct {
    hs_config_t cfg; hs_frame_decoder_t rx; hs_watchdog_t watchdog;
    uint8_t flags; uint8_t tx_head; uint8_t tx_tail;
    uint32_t hal_overruns; uint32_t servo_timeouts; uint32_t servo_errors; uint32_t failsafes;
    uint32_t nacks; uint32_t bus_stray; uint32_t tx_dropped;
    ...;
} hs_bridge_t;
#define HS_HOST_TX_SIZE ...
#define HS_CONFIG_IMAGE_MAX ...
void hs_config_defaults(hs_config_t *cfg);
uint8_t hs_config_serialize(const hs_config_t *cfg, uint8_t *buf, uint8_t max);
bool hs_config_deserialize(hs_config_t *cfg, const uint8_t *buf, uint8_t len);
void hs_bridge_init(hs_bridge_t *b, const hs_config_t *cfg, uint8_t reset_cause, bool config_defaulted);
void hs_bridge_host_rx(hs_bridge_t *b, uint8_t byte);
uint8_t hs_bridge_host_rx_buf(hs_bridge_t *b, const uint8_t *bytes, uint8_t n);
uint8_t hs_bridge_host_tx(hs_bridge_t *b, uint8_t *out, uint8_t max);
void hs_bridge_note_overrun(hs_bridge_t *b);
void hs_bridge_note_overruns(hs_bridge_t *b, uint8_t n);
void hs_bridge_tick_ms(hs_bridge_t *b, uint16_t elapsed_ms);
const hs_bus_xfer_t *hs_bridge_bus_next(hs_bridge_t *b);
bool hs_bridge_bus_rx(hs_bridge_t *b, uint8_t byte);
void hs_bridge_bus_timeout(hs_bridge_t *b);
void hs_bridge_bus_sent(hs_bridge_t *b);
bool hs_bridge_take_config_write(hs_bridge_t *b, hs_config_t *out);

size_t hs_native_sizeof_bridge(void);
"""

# Test-side glue compiled into the module, never into the firmware.
GLUE = """
#include "bridge.h"
#include "crc16.h"
#include "dxl.h"
#include "frame.h"
#include "hs_proto.h"
#include "watchdog.h"
size_t hs_native_sizeof_bridge(void) { return sizeof(hs_bridge_t); }
"""


def proto_cdef(header: Path) -> str:
    """cdef text from the generated hs_proto.h: every #define becomes an integer
    constant the compiler resolves, the rest (structs, prototypes) is plain C."""
    out = []
    for line in header.read_text().splitlines():
        s = line.strip()
        if s.startswith(("#ifndef", "#endif", "#include")) or s == "#define HS_PROTO_H":
            continue
        m = re.match(r"#define\s+(\w+)\s+\S", s)
        if m:
            out.append(f"#define {m.group(1)} ...")
            continue
        out.append(line)
    return "\n".join(out)


def make_ffi() -> FFI:
    ffi = FFI()
    ffi.cdef(proto_cdef(CORE / "hs_proto.h") + CORE_CDEF)
    sources = sorted(str(p) for p in CORE.glob("*.c"))
    ffi.set_source("helisnake._native", GLUE, sources=sources, include_dirs=[str(CORE)],
                   extra_compile_args=["-std=c99", "-O2", "-Wall", "-Wextra"])
    return ffi


def build() -> Path:
    """Compile under build/native and place the extension next to this file."""
    BUILD.mkdir(parents=True, exist_ok=True)
    so = Path(make_ffi().compile(tmpdir=str(BUILD), verbose=False))
    dest = PACKAGE / so.name
    shutil.copy2(so, dest)
    return dest


if __name__ == "__main__":
    print(f"built {build().relative_to(ROOT)}")
    sys.exit(0)
