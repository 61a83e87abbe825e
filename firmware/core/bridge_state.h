/* Full definitions of the bridge's state, so callers can allocate it
 * statically. Only bridge.c looks inside; the HAL treats it as opaque. */
#ifndef HS_BRIDGE_STATE_H
#define HS_BRIDGE_STATE_H

#include <stdbool.h>
#include <stdint.h>

#include "config.h"
#include "dxl.h"
#include "frame.h"
#include "hs_proto.h"
#include "link_failsafe.h"

/* One bus transaction for the HAL to carry out. */
typedef struct {
    const uint8_t *bytes;      /* complete instruction packet, FF FF .. checksum */
    uint8_t len;
    uint8_t baud;              /* Dynamixel baud value (bps = 2e6/(v+1)); the HAL reprograms UART1 if it differs */
    bool expect_reply;         /* false: call hs_bridge_bus_sent() once the last stop bit has left (TXC) */
    uint8_t reply_len;         /* the status packet expected (bytes), 0 for none: the HAL may wake on it */
    uint32_t reply_timeout_us; /* from end of transmission; derived from baud, return delay and reply length;
                                  at most HS_REPLY_TIMEOUT_MAX_US */
} hs_bus_xfer_t;

/* The CONFIG message's fields; the servos' return delay (CONFIG
 * return_delay x 2 us; factory 500 us) sizes reply timeouts and sweeps. */
typedef struct {
    uint8_t bus_baud;
    uint16_t watchdog_ms;
    uint32_t telemetry_mask;       /* bit i = servo table index i */
    uint16_t telemetry_period_ms;  /* a sweep (each selected servo read once) per period; 0: none */
    uint16_t joint_speed;
    uint8_t n_joints;
    uint8_t n_wheels;
    uint8_t ids[HS_MAX_SERVOS];    /* joints first, then wheels */
    uint16_t return_delay_us;
} hs_config_t;

/* The longest reply timeout the core asks for: the largest status packet at
 * the slowest baud (value 254) after the longest return delay (254 x 2 us). */
#define HS_REPLY_TIMEOUT_MAX_US \
    (508ul + (HS_DXL_STATUS_MAX * 11ul * 255ul / 2ul) * 5ul / 4ul + HS_REPLY_TIMEOUT_MARGIN_US)

#define HS_NO_READ 0xFFu
/* Room a READ leaves in the host TX buffer for a reply to the host's next
 * request (the largest: HS_MAX_WIRE wire bytes), so a telemetry stream never
 * crowds one out: READs wait, replies are not dropped. */
#define HS_REPLY_RESERVE HS_MAX_WIRE

/* The deferred message's payload: a TELEMETRY, or an ACK. */
#define HS_DUE_MAX HS_MAX_LEN_TELEMETRY

/* Largest instruction the bridge builds: a full UPDATE, SYNC_WRITE L=4. */
#define HS_BUS_TX_MAX (HS_DXL_OVERHEAD + 2u + 5u * HS_MAX_SERVOS)
#define HS_PT_PARAMS_MAX 64u

/* The wheel table driven since boot: bus baud and wheel ids, CRC-16 over the
 * bytes before crc. Written when a packet that sets wheel speeds first goes out
 * under a table; the AVR keeps the whole bridge in .noinit SRAM, so after a
 * reset that kept SRAM (watchdog, reset pin, brown-out: not a power-on) the
 * boot stop reaches the wheels that were turning, whatever config was active
 * then, saved or not (hs_bridge_boot_driven). */
typedef struct {
    uint8_t baud;
    uint8_t n_wheels;
    uint8_t ids[HS_MAX_WHEELS];
    uint16_t crc;
} hs_wheel_record_t;

typedef enum { HS_MOTION_JOINTS = 1, HS_MOTION_WHEELS, HS_MOTION_TORQUE, HS_MOTION_UPDATE } hs_motion_t;
#define HS_MOTION_KINDS 4u

typedef enum { HS_XFER_NONE = 0, HS_XFER_MOTION, HS_XFER_READ, HS_XFER_PT } hs_xfer_kind_t;

typedef struct {
    /* Hot fields first: on the AVR, offsets below 64 are reached with one
     * ldd/std from the struct pointer, which halves the bus path's cost. */
    uint8_t xfer_kind;         /* hs_xfer_kind_t of the transaction in flight */
    uint8_t n_order;
    uint8_t order[HS_MOTION_KINDS]; /* bus queue: each motion kind waits at most once, in order of arrival */
    bool pt_pending;
    uint8_t telem_left;        /* reads left in the current telemetry sweep */
    bool joints_with_speed;
    uint8_t wheels_pending;    /* wheel index mask */
    uint32_t read_pending;     /* READ requests, servo index mask */
    uint32_t joints_pending;   /* joint index mask */
    uint32_t torque_pending;   /* servo index masks */
    uint32_t torque_on;

    /* A motion SYNC_WRITE being built into bus_tx while its first bytes are
     * already on the wire (hs_bridge_bus_begin / hs_bridge_bus_fill). */
    uint8_t fill_kind;         /* hs_motion_t; 0 once the packet is complete */
    uint8_t fill_next;         /* next servo index to look at */
    uint8_t fill_end;          /* one past the last servo index */
    uint8_t fill_data_len;     /* L: data bytes per servo */
    uint8_t fill_pos;          /* bytes of bus_tx built so far */
    uint8_t fill_sum;          /* running checksum sum, id byte onwards */
    uint32_t fill_mask;        /* selected servos, bit i = index i */
    const uint8_t *update_src; /* an UPDATE's values still in the frame buffer, or NULL */
    uint8_t flags;             /* HS_STATUS_* */
    uint8_t xfer_index;        /* servo index of a READ */
    uint8_t prep_index;        /* servo index of the READ built ahead (hs_bridge_bus_prepare), or HS_NO_READ */
    uint8_t read_buf;          /* read_tx[read_buf]: the READ started last */

    hs_config_t cfg;
    hs_frame_decoder_t rx;
    hs_link_failsafe_t failsafe;

    /* Host TX: whole encoded frames, linear, compacted when the tail hits the end. */
    uint8_t tx_head;
    uint8_t tx_tail;
    uint8_t tx_seq;
    uint8_t tx[HS_HOST_TX_SIZE];
    uint8_t due_id;            /* a message not yet encoded (host_tx.c), 0 for none: an ACK or a TELEMETRY */
    uint8_t due_len;
    uint8_t due[HS_DUE_MAX];

    /* Latest commanded values; motion packets are built from them when the bus
     * is free, so a waiting packet always carries the newest command. */
    uint16_t goal[HS_MAX_JOINTS];
    uint16_t joint_speed[HS_MAX_JOINTS];
    uint16_t wheel_speed[HS_MAX_WHEELS];

    uint8_t telem_next;        /* background round-robin position in sweep[] */
    uint8_t n_sweep;           /* servos the telemetry sweep reads ... */
    uint8_t sweep[HS_MAX_SERVOS]; /* ... their indices, ascending (from cfg.telemetry_mask) */
    uint32_t read_timeout_us;  /* a telemetry READ's reply timeout at cfg's baud and return delay */
    uint16_t telem_ms;

    uint8_t pt_pkt[HS_DXL_OVERHEAD + HS_PT_PARAMS_MAX];
    uint8_t pt_len;
    uint8_t pt_baud;
    uint8_t pt_reply_len;

    /* The transaction in flight. */
    hs_bus_xfer_t xfer;
    hs_bus_xfer_t ahead;       /* hs_bridge_bus_ahead's answer */
    uint8_t bus_tx[HS_BUS_TX_MAX];
    uint8_t read_tx[2][8];     /* READ packets, HS_DXL_OVERHEAD + 2 bytes (a literal: the cffi cdef takes no inner [...]) */
    hs_dxl_parser_t bus_rx;

    uint8_t reset_cause;
    uint32_t host_baud;        /* reported in IDENTIFY; 0 when the HAL did not say */
    bool config_written;       /* SAVE_CONFIG: the HAL is to store cfg */
    uint8_t config_gen;        /* counts CONFIGs that changed cfg ... */
    uint8_t saving_gen;        /* ... and the one being saved */
    bool boot_stop_armed;      /* hs_bridge_boot(): stop the wheels at boot_stop_ms unless a session opens */
    bool boot_stop_pt;         /* ... through pt_pkt, to the driven record's wheels (hs_bridge_boot_driven) */
    bool pt_silent;            /* the packet in pt_pkt is the boot stop: no PASSTHROUGH_REPLY */
    bool record_due;           /* the next wheel packet writes `driven` (the table changed since) */
    uint16_t boot_stop_ms;     /* ms since hs_bridge_boot() */
    uint32_t hal_overruns;
    uint32_t servo_timeouts;
    uint32_t servo_errors;
    uint32_t failsafes;
    uint32_t nacks;
    uint32_t bus_stray;        /* bus bytes that belonged to no transaction */
    uint32_t tx_dropped;       /* replies that found the host TX buffer full */
    uint32_t bus_framing_errors; /* bus bytes the HAL dropped for a bad stop bit */
    uint32_t bus_overruns;     /* bus bytes lost: UART data overrun or RX ring full */
    uint32_t bus_aborts;       /* transactions the HAL abandoned at their deadline */
    hs_wheel_record_t driven;  /* last: kept across resets in .noinit on the AVR */
} hs_bridge_t;

#endif
