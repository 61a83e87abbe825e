/* Messages to the host: whole encoded frames in the linear host TX buffer,
 * and the deferred message (see host_tx.h). The lowest of the bridge's parts with
 * code: it calls nothing of theirs. */
#include "host_tx.h"

#include <string.h>

static void encode(hs_bridge_t *b, uint8_t msg_id, const uint8_t *payload, uint8_t len)
{
    if (b->tx_head && HS_HOST_TX_SIZE - b->tx_tail < HS_FRAME_WIRE_LEN(len)) {
        memmove(b->tx, b->tx + b->tx_head, (size_t)(b->tx_tail - b->tx_head));
        b->tx_tail = (uint8_t)(b->tx_tail - b->tx_head);
        b->tx_head = 0;
    }
    uint8_t n = hs_frame_encode(b->tx_seq, msg_id, payload, len, b->tx + b->tx_tail,
                                (uint8_t)(HS_HOST_TX_SIZE - b->tx_tail));
    if (!n) {
        b->tx_dropped++;
        return;
    }
    b->tx_tail = (uint8_t)(b->tx_tail + n);
    b->tx_seq++;
}

/* The deferred message (an ACK, or a TELEMETRY from a reply just taken) is
 * encoded only when the next message goes out or the HAL asks for host bytes,
 * so what starts the bus (a HOLD, the next READ) does so first. At most one
 * waits: deferring another encodes the one before. */
static void flush_due(hs_bridge_t *b)
{
    uint8_t id = b->due_id;
    if (!id)
        return;
    b->due_id = 0;
    encode(b, id, b->due, b->due_len);
}

void hsb_send_payload(hs_bridge_t *b, uint8_t msg_id, const uint8_t *payload, uint8_t len)
{
    flush_due(b);
    encode(b, msg_id, payload, len);
}

bool hsb_tx_room(const hs_bridge_t *b, uint8_t payload_len)
{
    uint8_t need = (uint8_t)HS_FRAME_WIRE_LEN(payload_len);
    if (b->due_id)
        need = (uint8_t)(need + HS_FRAME_WIRE_LEN(b->due_len));
    return HS_HOST_TX_SIZE - (b->tx_tail - b->tx_head) >= need;
}

void hsb_send_msg(hs_bridge_t *b, uint8_t msg_id, const hs_msg_t *m)
{
    uint8_t p[HS_MAX_PAYLOAD];
    int n = hs_msg_encode(msg_id, m, p);
    if (n >= 0)
        hsb_send_payload(b, msg_id, p, (uint8_t)n);
}

uint8_t *hsb_defer(hs_bridge_t *b, uint8_t msg_id, uint8_t len)
{
    flush_due(b);
    b->due_id = msg_id;
    b->due_len = len;
    return b->due;
}

void hsb_send_ack(hs_bridge_t *b, uint8_t seq, uint8_t msg_id)
{
    uint8_t *p = hsb_defer(b, HS_MSG_ACK, 2);
    p[0] = seq;
    p[1] = msg_id;
}

void hsb_send_nack(hs_bridge_t *b, uint8_t seq, uint8_t msg_id, uint8_t reason, uint8_t detail)
{
    uint8_t p[4] = {seq, msg_id, reason, detail};
    b->nacks++;
    hsb_send_payload(b, HS_MSG_NACK, p, sizeof p);
}

void hsb_send_identify(hs_bridge_t *b)
{
    hs_msg_t m;
    hs_msg_identify_t *id = &m.identify;
    const hs_frame_counters_t *c = &b->rx.count;
    id->fw_major = HS_FW_VERSION_MAJOR;
    id->fw_minor = HS_FW_VERSION_MINOR;
    id->fw_patch = HS_FW_VERSION_PATCH;
    id->spec_hash = HS_SPEC_HASH;
    id->bus_baud = b->cfg.bus_baud;
    id->watchdog_ms = b->cfg.watchdog_ms;
    id->reset_cause = b->reset_cause;
    id->frames_ok = c->ok;
    id->frame_errors = c->crc_errors + c->framing_errors + c->overruns;
    id->host_baud = b->host_baud;
    id->n_joints = b->cfg.n_joints;
    id->n_wheels = b->cfg.n_wheels;
    id->ids_count = hsb_n_servos(&b->cfg);
    memcpy(id->ids, b->cfg.ids, id->ids_count);
    hsb_send_msg(b, HS_MSG_IDENTIFY, &m);
}

void hsb_send_status(hs_bridge_t *b)
{
    hs_msg_t m;
    hs_msg_status_t *s = &m.status;
    const hs_frame_counters_t *c = &b->rx.count;
    s->flags = b->flags;
    s->frames_ok = c->ok;
    s->crc_errors = c->crc_errors;
    s->framing_errors = c->framing_errors;
    s->overruns = c->overruns + b->hal_overruns;
    s->frames_lost = c->lost;
    s->servo_timeouts = b->servo_timeouts;
    s->servo_errors = b->servo_errors;
    s->failsafes = b->failsafes;
    s->nacks = b->nacks;
    s->reset_cause = b->reset_cause;
    s->bus_framing_errors = b->bus_framing_errors;
    s->bus_overruns = b->bus_overruns;
    s->tx_dropped = b->tx_dropped;
    s->bus_aborts = b->bus_aborts;
    hsb_send_msg(b, HS_MSG_STATUS, &m);
}

void hsb_send_config_info(hs_bridge_t *b)
{
    hs_msg_t m;
    hs_msg_config_info_t *ci = &m.config_info;
    ci->bus_baud = b->cfg.bus_baud;
    ci->watchdog_ms = b->cfg.watchdog_ms;
    ci->telemetry_mask = b->cfg.telemetry_mask;
    ci->telemetry_period_ms = b->cfg.telemetry_period_ms;
    ci->joint_speed = b->cfg.joint_speed;
    ci->n_joints = b->cfg.n_joints;
    ci->n_wheels = b->cfg.n_wheels;
    ci->return_delay = (uint8_t)(b->cfg.return_delay_us / 2u);
    ci->ids_count = hsb_n_servos(&b->cfg);
    memcpy(ci->ids, b->cfg.ids, ci->ids_count);
    hsb_send_msg(b, HS_MSG_CONFIG_INFO, &m);
}

/* The deferred frame encoded straight into the HAL's space, without the stop
 * in tx[] and the copy out (a TELEMETRY's 21 bytes: about 180 cycles on the
 * AVR, firmware/sim/profile.py); 0 when it does not fit there (the HAL's ring
 * wraps, or is nearly full), and it then goes through tx[]. */
static COLD uint8_t encode_due_into(hs_bridge_t *b, uint8_t *out, uint8_t max)
{
    uint8_t n = hs_frame_encode(b->tx_seq, b->due_id, b->due, b->due_len, out, max);
    if (n) {
        b->due_id = 0;
        b->tx_seq++;
    }
    return n;
}

static COLD uint8_t copy_out(hs_bridge_t *b, uint8_t *out, uint8_t max)
{
    uint8_t n = (uint8_t)(b->tx_tail - b->tx_head);
    if (n > max)
        n = max;
    memcpy(out, b->tx + b->tx_head, n);
    b->tx_head = (uint8_t)(b->tx_head + n);
    if (b->tx_head == b->tx_tail)
        b->tx_head = b->tx_tail = 0;
    return n;
}

/* Called on every pass of the HAL's loop: the paths that do something are
 * out of line, so the common one (nothing to send) is a few loads. */
uint8_t hs_bridge_host_tx(hs_bridge_t *b, uint8_t *out, uint8_t max)
{
    if (b->due_id) {
        /* a telemetry sweep's common case: one deferred frame, nothing older waiting */
        if (b->tx_tail == b->tx_head) {
            uint8_t n = encode_due_into(b, out, max);
            if (n)
                return n;
        }
        flush_due(b);
    }
    if (b->tx_tail == b->tx_head)
        return 0; /* the common pass: nothing to send */
    return copy_out(b, out, max);
}
