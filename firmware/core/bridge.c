/* Bridge logic: init and boot, ticks, and the bus side: requests, replies,
 * timeouts (see bridge.h). Host dispatch is in host_dispatch.c, beside this
 * file; below both are the SYNC_WRITE builder (sync_write.c), the config
 * image (config_image.c), the commanded values (motion_state.c) and the
 * messages to the host (host_tx.c); bridge_util.h draws the order. */
#include "host_tx.h"
#include "motion_state.h"
#include "sync_write.h"

#include <string.h>

#define TELEMETRY_ADDR HS_DXL_ADDR_PRESENT_POSITION
#define TELEMETRY_LEN 8u

void hs_bridge_init(hs_bridge_t *b, const hs_config_t *cfg, uint8_t reset_cause, bool config_defaulted)
{
    memset(b, 0, sizeof *b);
    hs_frame_decoder_init(&b->rx);
    hs_link_failsafe_init(&b->failsafe, cfg->watchdog_ms);
    hs_dxl_parser_reset(&b->bus_rx);
    hsb_apply_config(b, cfg);
    b->reset_cause = reset_cause;
    if (config_defaulted)
        b->flags |= HS_STATUS_CONFIG_DEFAULTED | HS_STATUS_CONFIG_UNSAVED;
}

void hs_bridge_boot(hs_bridge_t *b, uint32_t host_baud)
{
    b->host_baud = host_baud;
    /* Defaults name wheels too, but a blank board cannot know they are ours. */
    b->boot_stop_armed = !(b->flags & HS_STATUS_CONFIG_DEFAULTED) && b->cfg.n_wheels;
    b->boot_stop_ms = 0;
    hsb_send_status(b);
}

void hs_bridge_note_overrun(hs_bridge_t *b)
{
    b->hal_overruns++;
}

void hs_bridge_note_overruns(hs_bridge_t *b, uint8_t n)
{
    b->hal_overruns += n;
}

void hs_bridge_note_bus_errors(hs_bridge_t *b, uint8_t framing, uint8_t overruns)
{
    b->bus_framing_errors += framing;
    b->bus_overruns += overruns;
}

bool hs_wheel_record_valid(const hs_wheel_record_t *r)
{
    return r->n_wheels >= 1 && r->n_wheels <= HS_MAX_WHEELS && r->baud >= 1 && r->baud <= 254 &&
           r->crc == hsb_record_crc(r);
}

void hs_bridge_boot_driven(hs_bridge_t *b, const hs_wheel_record_t *driven)
{
    if (!hs_wheel_record_valid(driven))
        return;
    b->driven = *driven;
    /* Speed 0 to every wheel of the record, built now into the passthrough
     * slot, which nothing else uses before a session opens (and a session
     * cancels the boot stop). */
    hs_dxl_sync_t s;
    static const uint8_t zero[2] = {0, 0};
    hs_dxl_sync_begin(&s, b->pt_pkt, sizeof b->pt_pkt, HS_DXL_ADDR_MOVING_SPEED, 2);
    for (uint8_t i = 0; i < driven->n_wheels; i++)
        hs_dxl_sync_add(&s, driven->ids[i], zero);
    b->pt_len = hs_dxl_sync_end(&s);
    b->pt_baud = driven->baud;
    b->pt_reply_len = 0;
    b->boot_stop_pt = true;
    b->boot_stop_armed = true;
    b->boot_stop_ms = 0;
}

static COLD void boot_tick(hs_bridge_t *b, uint16_t elapsed_ms)
{
    uint32_t t = (uint32_t)b->boot_stop_ms + elapsed_ms;
    if (t < HS_BOOT_STOP_MS) {
        b->boot_stop_ms = (uint16_t)t;
        return;
    }
    b->boot_stop_armed = false;
    if (b->boot_stop_pt) {
        b->pt_pending = true;
        b->pt_silent = true;
    } else {
        hsb_stop_wheels(b);
    }
}

void hs_bridge_tick_ms(hs_bridge_t *b, uint16_t elapsed_ms)
{
    hsb_commit_update(b);
    if (b->boot_stop_armed)
        boot_tick(b, elapsed_ms);
    if (hs_link_failsafe_tick(&b->failsafe, elapsed_ms)) {
        hsb_stop_wheels(b); /* joints keep their goal; torque is never touched */
        b->flags |= HS_STATUS_FAILSAFE;
        b->failsafes++;
        hsb_send_status(b);
    }
    uint16_t period = b->cfg.telemetry_period_ms;
    /* no session, no sweep: nothing reaches the bus before the host asks
     * (a stored telemetry config starts its first period at the HELLO) */
    if (!period || !b->n_sweep || !(b->flags & HS_STATUS_SESSION))
        return;
    uint32_t t = (uint32_t)b->telem_ms + elapsed_ms;
    if (t >= period) {
        /* a new sweep: every selected servo once; one still unfinished is
         * not stacked up, its servos simply come next */
        b->telem_left = b->n_sweep;
        /* t % period without the 32-bit division (400 cycles on the AVR):
         * elapsed_ms is a tick or a few, far below a period */
        while (t >= period)
            t -= period;
    }
    b->telem_ms = (uint16_t)t;
}

static uint8_t servo_id(const hs_bridge_t *b, uint8_t index)
{
    return b->cfg.ids[index];
}

/* Next servo index of mask at or after start, wrapping; n > 0 and mask != 0. */
static uint8_t next_in_mask(uint32_t mask, uint8_t start, uint8_t n)
{
    uint8_t i = start < n ? start : 0;
    /* the mask shifted along by one a step: a variable 32-bit shift is a loop
     * on the AVR, and wrapping by compare (a % is a 200-cycle call) */
    uint32_t m = mask >> i;
    for (uint8_t k = n; k; k--) {
        if (m & 1u)
            return i;
        m >>= 1;
        if (++i == n) {
            i = 0;
            m = mask;
        }
    }
    return 0;
}

static const hs_bus_xfer_t *start(hs_bridge_t *b, uint8_t kind, const uint8_t *bytes, uint8_t len,
                                  uint8_t baud, uint8_t reply_len)
{
    b->xfer_kind = kind;
    b->xfer.bytes = bytes;
    b->xfer.len = len;
    b->xfer.baud = baud;
    b->xfer.expect_reply = reply_len != 0;
    b->xfer.reply_len = reply_len;
    b->xfer.reply_timeout_us = reply_len ? hsb_reply_timeout_us(&b->cfg, baud, reply_len) : 0;
    hs_dxl_parser_reset(&b->bus_rx);
    return &b->xfer;
}

/* A READ of the telemetry registers, the commonest packet: its bytes written
 * out (FF FF id 04 02 addr L chk) and its reply timeout worked out once per
 * config (motion_state.c), not through the generic builders. Two buffers:
 * the next READ is built into one (hs_bridge_bus_prepare) while the other is
 * still on the wire. */
#define READ_LEN (HS_DXL_OVERHEAD + 2u)
#define READ_REPLY_LEN (HS_DXL_OVERHEAD + TELEMETRY_LEN)
#define READ_SUM_BUT_ID (4u + HS_DXL_READ + TELEMETRY_ADDR + TELEMETRY_LEN)
#if READ_LEN != 8u
#error "bridge_state.h sizes read_tx for an 8-byte READ"
#endif
static void build_read(hs_bridge_t *b, uint8_t index)
{
    uint8_t *q = b->read_tx[b->read_buf ^ 1u], id = servo_id(b, index);
    q[0] = 0xFF;
    q[1] = 0xFF;
    q[2] = id;
    q[3] = 4u;
    q[4] = HS_DXL_READ;
    q[5] = TELEMETRY_ADDR;
    q[6] = TELEMETRY_LEN;
    q[7] = (uint8_t)~(uint8_t)(id + READ_SUM_BUT_ID);
    b->prep_index = index;
}

/* Starts the READ build_read() made. */
static const hs_bus_xfer_t *start_read(hs_bridge_t *b)
{
    b->read_buf ^= 1u;
    b->xfer_index = b->prep_index;
    b->prep_index = HS_NO_READ;
    b->xfer_kind = HS_XFER_READ;
    b->xfer.bytes = b->read_tx[b->read_buf];
    b->xfer.len = READ_LEN;
    b->xfer.baud = b->cfg.bus_baud;
    b->xfer.expect_reply = true;
    b->xfer.reply_len = READ_REPLY_LEN;
    b->xfer.reply_timeout_us = b->read_timeout_us;
    hs_dxl_parser_reset(&b->bus_rx);
    return &b->xfer;
}

/* The next servo to read, its turn taken: a READ request's first, then the
 * telemetry sweep's (listed once per config: no mask to search); HS_NO_READ
 * when none is due. */
static uint8_t pick_read(hs_bridge_t *b)
{
    uint8_t n = hsb_n_servos(&b->cfg);
    if (!n)
        return HS_NO_READ;
    if (b->read_pending) {
        uint8_t i = next_in_mask(b->read_pending, 0, n);
        b->read_pending &= ~((uint32_t)1 << i);
        return i;
    }
    if (b->telem_left && b->n_sweep) {
        uint8_t k = b->telem_next;
        if (k >= b->n_sweep)
            k = 0;
        b->telem_left--;
        b->telem_next = (uint8_t)(k + 1u);
        return b->sweep[k];
    }
    return HS_NO_READ;
}

void hs_bridge_bus_prepare(hs_bridge_t *b)
{
    if (b->prep_index != HS_NO_READ)
        return;
    uint8_t i = pick_read(b);
    if (i != HS_NO_READ)
        build_read(b, i);
}

static COLD const hs_bus_xfer_t *begin_request(hs_bridge_t *b, uint8_t *ready)
{
    const hs_bus_xfer_t *x = 0;
    if (b->pt_pending && (b->pt_silent || hsb_tx_room(b, HS_MAX_LEN_PASSTHROUGH_REPLY))) {
        b->pt_pending = false;
        x = start(b, HS_XFER_PT, b->pt_pkt, b->pt_len, b->pt_baud, b->pt_reply_len);
    } else if (!hsb_tx_room(b, HS_MAX_LEN_TELEMETRY + HS_REPLY_RESERVE)) {
        return 0; /* a read leaves room for the largest reply to a request (no GET_STATUS goes unanswered) */
    } else {
        if (b->prep_index == HS_NO_READ) {
            uint8_t i = pick_read(b);
            if (i == HS_NO_READ)
                return 0;
            build_read(b, i);
        }
        x = start_read(b);
    }
    *ready = x->len;
    return x;
}

const hs_bus_xfer_t *hs_bridge_bus_begin(hs_bridge_t *b, uint8_t *ready)
{
    if (b->xfer_kind != HS_XFER_NONE)
        return 0;
    if (b->n_order) {
        /* an UPDATE is queued only with servos in the table */
        const hs_bus_xfer_t *x = b->n_order == 1 && b->order[0] == HS_MOTION_UPDATE ? hsb_begin_update(b, ready)
                                                                                     : hsb_begin_queued(b, ready);
        if (x)
            return x;
    }
    if (!b->pt_pending && !b->read_pending && !b->telem_left && b->prep_index == HS_NO_READ)
        return 0; /* the idle pass: a handful of loads */
    return begin_request(b, ready);
}

const hs_bus_xfer_t *hs_bridge_bus_next(hs_bridge_t *b)
{
    uint8_t ready;
    const hs_bus_xfer_t *x = hs_bridge_bus_begin(b, &ready);
    if (x)
        while (ready < x->len)
            ready = hs_bridge_bus_fill(b);
    return x;
}

/* q: the 8 bytes read from address 36, or NULL when the reply carried none.
 * Deferred: its frame is encoded once the next request is on the wire
 * (host_tx.c), off the path between one reply and the next request. The
 * payload (spec.toml TELEMETRY: index, id, flags, error, then position, speed,
 * load as u16 little-endian, voltage, temperature) ends in the servo's own
 * registers from address 36 in their order, so those 8 bytes go in as they
 * came; tests/protocol/test_bridge.py checks it against the spec's decoder. */
#define TELEMETRY_HEAD 4u
#if HS_MAX_LEN_TELEMETRY != TELEMETRY_HEAD + TELEMETRY_LEN
#error "TELEMETRY is no longer index, id, flags, error and the 8 register bytes"
#endif
static void send_telemetry(hs_bridge_t *b, uint8_t flags, uint8_t error, const uint8_t *q)
{
    uint8_t *p = hsb_defer(b, HS_MSG_TELEMETRY, HS_MAX_LEN_TELEMETRY);
    uint8_t index = b->xfer_index;
    p[0] = index;
    p[1] = servo_id(b, index);
    p[2] = flags;
    p[3] = error;
    /* on the path from one reply to the next request: a block copy */
    if (q)
        memcpy(p + TELEMETRY_HEAD, q, TELEMETRY_LEN);
    else
        memset(p + TELEMETRY_HEAD, 0, TELEMETRY_LEN);
}

static void send_pt_reply(hs_bridge_t *b, uint8_t result, const hs_dxl_parser_t *p)
{
    hs_msg_t m;
    hs_msg_passthrough_reply_t *r = &m.passthrough_reply;
    r->result = result;
    r->packet_count = p ? hs_dxl_status_len(p) : 0;
    if (p)
        memcpy(r->packet, p->pkt, r->packet_count);
    hsb_send_msg(b, HS_MSG_PASSTHROUGH_REPLY, &m);
}

bool hs_bridge_bus_rx(hs_bridge_t *b, uint8_t byte)
{
    /* A broadcast PASSTHROUGH is in flight without awaiting anything. */
    bool waiting = b->xfer.expect_reply && (b->xfer_kind == HS_XFER_READ || b->xfer_kind == HS_XFER_PT);
    if (!waiting) {
        b->bus_stray++;
        return false;
    }
    hs_dxl_result_t r = hs_dxl_parser_rx(&b->bus_rx, byte);
    if (r == HS_DXL_MORE)
        return false;
    const hs_dxl_parser_t *p = &b->bus_rx;
    bool good = r == HS_DXL_STATUS_OK;
    if (b->xfer_kind == HS_XFER_PT) {
        send_pt_reply(b, good ? HS_PT_OK : HS_PT_BAD_CHECKSUM, p);
    } else if (good && hs_dxl_status_id(p) != servo_id(b, b->xfer_index)) {
        b->bus_stray += hs_dxl_status_len(p); /* someone else's packet: keep waiting */
        return false;
    } else if (!good) {
        b->servo_errors++;
        send_telemetry(b, HS_TELEM_BAD_CHECKSUM, 0, 0);
    } else {
        /* An error status may come without the data (instruction error). */
        bool data = hs_dxl_status_n_params(p) == TELEMETRY_LEN;
        if (hs_dxl_status_error(p) || !data)
            b->servo_errors++;
        send_telemetry(b, HS_TELEM_ANSWERED, hs_dxl_status_error(p), data ? hs_dxl_status_params(p) : 0);
    }
    b->xfer_kind = HS_XFER_NONE;
    return true;
}

/* The whole reply of a READ in one run, the common case: checked in one pass
 * (header, id, length, checksum) instead of byte by byte through the parser.
 * Anything else goes through hs_bridge_bus_rx(), which resyncs and counts. */
static bool is_read_reply_head(const hs_bridge_t *b, const uint8_t *p, uint8_t n)
{
    return n >= READ_REPLY_LEN && b->xfer_kind == HS_XFER_READ && b->bus_rx.pos == 0 && p[0] == 0xFF &&
           p[1] == 0xFF && p[2] == servo_id(b, b->xfer_index) && p[3] == TELEMETRY_LEN + 2u;
}

static bool read_reply_sum_ok(const uint8_t *p)
{
    uint8_t sum = 0;
    for (uint8_t i = 2; i < READ_REPLY_LEN; i++)
        sum = (uint8_t)(sum + p[i]);
    return sum == 0xFF; /* ~(id + len + err + params) == chk */
}

static bool is_whole_read_reply(const hs_bridge_t *b, const uint8_t *p, uint8_t n)
{
    return is_read_reply_head(b, p, n) && read_reply_sum_ok(p);
}

static void take_whole_read_reply(hs_bridge_t *b, const uint8_t *p)
{
    if (p[4])
        b->servo_errors++;
    send_telemetry(b, HS_TELEM_ANSWERED, p[4], p + 5);
    b->xfer_kind = HS_XFER_NONE;
}

uint8_t hs_bridge_bus_rx_buf(hs_bridge_t *b, const uint8_t *bytes, uint8_t n, bool *done)
{
    *done = false;
    if (is_whole_read_reply(b, bytes, n)) {
        take_whole_read_reply(b, bytes);
        *done = true;
        return READ_REPLY_LEN;
    }
    for (uint8_t i = 0; i < n;)
        if (hs_bridge_bus_rx(b, bytes[i++])) {
            *done = true;
            return i;
        }
    return n;
}

const hs_bus_xfer_t *hs_bridge_bus_ahead(hs_bridge_t *b, const uint8_t *bytes, uint8_t n)
{
    /* What hs_bridge_bus_rx_buf() then hs_bridge_bus_begin() would do, without
     * doing it: the reply completes the READ (so the transaction ends), no
     * motion or PASSTHROUGH comes first, a READ is built ahead, and the host
     * buffer keeps room for its reply and a request's after the TELEMETRY this
     * reply defers (counted on top of begin's own test, so begin is sure to
     * agree). */
    if (b->n_order || b->pt_pending || b->prep_index == HS_NO_READ || !is_read_reply_head(b, bytes, n))
        return 0;
    if (!hsb_tx_room(b, (uint8_t)(HS_MAX_LEN_TELEMETRY + HS_REPLY_RESERVE + HS_FRAME_WIRE_LEN(HS_MAX_LEN_TELEMETRY))))
        return 0;
    hs_bus_xfer_t *x = &b->ahead;
    x->bytes = b->read_tx[b->read_buf ^ 1u];
    x->len = READ_LEN;
    x->baud = b->cfg.bus_baud;
    x->expect_reply = true;
    x->reply_len = READ_REPLY_LEN;
    x->reply_timeout_us = b->read_timeout_us;
    return x;
}

void hs_bridge_bus_take_ahead(hs_bridge_t *b, const uint8_t *reply)
{
    if (read_reply_sum_ok(reply)) {
        take_whole_read_reply(b, reply);
        return;
    }
    /* What hs_bridge_bus_rx() makes of it: the parser, at its start, takes
     * the 14 bytes the header announces and finds the checksum wrong. */
    b->servo_errors++;
    send_telemetry(b, HS_TELEM_BAD_CHECKSUM, 0, 0);
    b->xfer_kind = HS_XFER_NONE;
}

void hs_bridge_bus_timeout(hs_bridge_t *b)
{
    b->fill_kind = 0;
    if (b->xfer_kind == HS_XFER_READ) {
        b->servo_timeouts++;
        send_telemetry(b, 0, 0, 0);
    } else if (b->xfer_kind == HS_XFER_PT) {
        send_pt_reply(b, HS_PT_TIMEOUT, 0);
    }
    b->xfer_kind = HS_XFER_NONE;
}

void hs_bridge_bus_abort(hs_bridge_t *b)
{
    b->bus_aborts++;
    b->fill_kind = 0;
    if (b->xfer_kind == HS_XFER_READ)
        send_telemetry(b, 0, 0, 0);
    else if (b->xfer_kind == HS_XFER_PT && !b->pt_silent)
        send_pt_reply(b, HS_PT_TIMEOUT, 0);
    b->pt_silent = false;
    b->xfer_kind = HS_XFER_NONE;
}

void hs_bridge_bus_sent(hs_bridge_t *b)
{
    b->fill_kind = 0;
    if (b->xfer_kind == HS_XFER_PT && !b->pt_silent)
        send_pt_reply(b, HS_PT_NO_REPLY_EXPECTED, 0);
    b->pt_silent = false;
    b->xfer_kind = HS_XFER_NONE;
}

void hs_bridge_config_saved(hs_bridge_t *b)
{
    if (b->saving_gen == b->config_gen)
        b->flags &= (uint8_t)~HS_STATUS_CONFIG_UNSAVED;
}

bool hs_bridge_take_config_write(hs_bridge_t *b, hs_config_t *out)
{
    if (!b->config_written)
        return false;
    b->config_written = false;
    *out = b->cfg;
    return true;
}

void hs_bridge_report_range(hs_bridge_t *b, uint8_t count, uint8_t status, uint8_t device_status,
                            uint16_t range_mm)
{
    /* Outside a session nobody listens; with the host ring full the reading is
     * dropped (counted), as a stale one is worth nothing by the next. */
    if (!(b->flags & HS_STATUS_SESSION))
        return;
    hs_msg_t m;
    m.range.count = count;
    m.range.status = status;
    m.range.device_status = device_status;
    m.range.range_mm = range_mm;
    hsb_send_msg(b, HS_MSG_RANGE, &m);
}
