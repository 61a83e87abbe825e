/* The commanded values and the motion queue (see motion_state.h). */
#include "motion_state.h"

#include "crc16.h"

void hsb_enqueue(hs_bridge_t *b, hs_motion_t kind)
{
    for (uint8_t i = 0; i < b->n_order; i++)
        if (b->order[i] == kind)
            return; /* already waiting: it will carry the newest values */
    b->order[b->n_order++] = (uint8_t)kind;
}

static void clear_motion(hs_bridge_t *b)
{
    b->n_order = 0;
    b->joints_pending = 0;
    b->joints_with_speed = false;
    b->wheels_pending = 0;
    b->torque_pending = 0;
    b->torque_on = 0;
}

/* One speed for every wheel: DRIVE, and the failsafe's and HOLD's stop. */
uint8_t hsb_all_wheels(hs_bridge_t *b, uint16_t speed)
{
    /* on the DRIVE latency path: the mask built with the stores, no
     * variable shift (a loop on the AVR) */
    uint16_t *w = b->wheel_speed;
    uint8_t mask = 0;
    for (uint8_t i = b->cfg.n_wheels; i; i--) {
        *w++ = speed;
        mask = (uint8_t)((mask << 1) | 1u);
    }
    return mask;
}

void hsb_stop_wheels(hs_bridge_t *b)
{
    b->wheels_pending = hsb_all_wheels(b, 0);
    if (b->wheels_pending)
        hsb_enqueue(b, HS_MOTION_WHEELS);
}

void hsb_apply_config(hs_bridge_t *b, const hs_config_t *cfg)
{
    b->cfg = *cfg;
    for (uint8_t i = 0; i < HS_MAX_JOINTS; i++) {
        b->goal[i] = WHEEL_GOAL_IGNORED;
        b->joint_speed[i] = cfg->joint_speed;
    }
    for (uint8_t i = 0; i < HS_MAX_WHEELS; i++)
        b->wheel_speed[i] = 0;
    /* Waiting commands and reads name servo indices of the old table. */
    clear_motion(b);
    b->read_pending = 0;
    b->telem_next = 0;
    b->telem_left = 0;
    b->prep_index = HS_NO_READ;
    /* the telemetry sweep as a list, and its READ's timeout (bridge.c) */
    uint8_t n = hsb_n_servos(cfg), k = 0;
    uint32_t m = cfg->telemetry_mask;
    for (uint8_t i = 0; i < n; i++, m >>= 1)
        if (m & 1u)
            b->sweep[k++] = i;
    b->n_sweep = k;
    b->read_timeout_us = hsb_reply_timeout_us(cfg, cfg->bus_baud, HS_DXL_OVERHEAD + 8u);
    b->telem_ms = 0;
    b->failsafe.timeout_ms = cfg->watchdog_ms;
    b->record_due = true;
}

uint16_t hsb_record_crc(const hs_wheel_record_t *r)
{
    return hs_crc16(&r->baud, (uint16_t)(2u + HS_MAX_WHEELS));
}

COLD void hsb_note_driven(hs_bridge_t *b)
{
    hs_wheel_record_t *r = &b->driven;
    uint8_t nw = b->cfg.n_wheels;
    uint16_t turning = 0;
    for (uint8_t i = 0; i < nw; i++)
        turning |= b->wheel_speed[i] & WHEEL_SPEED_MAGNITUDE;
    if (!turning)
        return; /* a stop turns nothing: the old record still names the last wheels that turned */
    b->record_due = false;
    r->baud = b->cfg.bus_baud;
    r->n_wheels = nw;
    for (uint8_t i = 0; i < HS_MAX_WHEELS; i++)
        r->ids[i] = i < nw ? b->cfg.ids[b->cfg.n_joints + i] : 0;
    r->crc = hsb_record_crc(r);
}

/* The values of an UPDATE taken by take_update() still sit in the frame
 * buffer; they are copied before the next byte can overwrite it and before
 * anything reads or changes the commanded values. */
COLD void hsb_copy_update(hs_bridge_t *b)
{
    const uint8_t *v = b->update_src;
    b->update_src = 0;
    uint16_t *g = b->goal;
    for (uint8_t i = b->cfg.n_joints; i; i--, v += 2)
        *g++ = hsb_get16(v);
    g = b->wheel_speed;
    for (uint8_t i = b->cfg.n_wheels; i; i--, v += 2)
        *g++ = hsb_get16(v);
}

