#include "frame.h"

#include <string.h>

#include "crc16.h"

#define MARK HS_FRAME_TRAILER_MARK
#define NO_CODE 0xFFu /* last_code before the first byte: never a position */

/* Positions are uint8_t below 0xFF, and a COBS code of 0xFF (254 data bytes)
 * cannot fit a body, so a frame that holds one never completes its chain. */
#if HS_MAX_BODY >= 0xFF - 1
#error "the in-place decoder and the encoder need frame bodies shorter than one COBS block"
#endif

static void restart(hs_frame_decoder_t *d)
{
    d->pos = 0;
    d->next_code = 0;
    d->last_code = NO_CODE;
    d->crc = 0xFFFFu;
    d->overlong = false;
}

void hs_frame_decoder_init(hs_frame_decoder_t *d)
{
    hs_frame_counters_t zero = {0, 0, 0, 0, 0};
    restart(d);
    d->crc1 = d->crc2 = d->crc3 = 0xFFFFu;
    d->frame_len = HS_FRAME_HEADER_LEN;
    d->next_seq = 0;
    d->gap = 0;
    d->synced = false;
    d->count = zero;
}

/* The body is pos bytes: n COBS bytes, then the trailer. The COBS code chain
 * is complete when its last block ends exactly at n, so the trailer's first
 * byte was taken as a code byte (and zeroed): its value is the step it made. */
static bool end_of_frame(hs_frame_decoder_t *d)
{
    const uint8_t pos = d->pos;
    const uint8_t n = (uint8_t)(pos - HS_FRAME_TRAILER_LEN);
    const bool overlong = d->overlong;
    const bool complete = pos >= 1u + HS_FRAME_TRAILER_LEN && d->last_code == n;
    const uint8_t t0 = (uint8_t)(d->next_code - n);
    const uint16_t crc = d->crc3;

    restart(d);
    if (overlong) {
        d->count.overruns++;
        return false;
    }
    if (!pos)
        return false;
    /* complete also means pos >= 4, so the trailer bytes exist */
    const uint8_t *t = complete ? d->raw + n : 0; /* T1 T2 (raw[i] holds body byte i + 1) */
    if (!t || !(t0 & t[0] & t[1] & MARK) || (t[1] & 0x7C) || n - 1u < HS_FRAME_HEADER_LEN) {
        d->count.framing_errors++;
        return false;
    }
    uint16_t sent = (uint16_t)((t0 & 0x7Fu) | ((t[0] & 0x7Fu) << 7) | ((uint16_t)(t[1] & 0x03u) << 14));
    if (sent != crc) {
        d->count.crc_errors++;
        return false;
    }
    uint8_t seq = d->raw[0];
    d->gap = d->synced ? (uint8_t)(seq - d->next_seq) : 0u;
    d->count.lost += d->gap;
    d->synced = true;
    d->next_seq = (uint8_t)(seq + 1u);
    d->count.ok++;
    d->frame_len = (uint8_t)(n - 1u);
    return true;
}

uint8_t hs_frame_rx_buf(hs_frame_decoder_t *d, const uint8_t *bytes, uint8_t n, bool *good)
{
    /* The per-byte state lives in registers for the whole run. */
    uint8_t pos = d->pos, next_code = d->next_code, last_code = d->last_code;
    uint16_t crc = d->crc, crc1 = d->crc1, crc2 = d->crc2, crc3 = d->crc3;
    uint8_t *raw = d->raw;
    uint8_t i = 0;
    *good = false;
    while (i < n) {
        uint8_t c = bytes[i++];
        if (c == HS_FRAME_DELIMITER) {
            d->pos = pos;
            d->next_code = next_code;
            d->last_code = last_code;
            d->crc3 = crc3;
            bool ok = end_of_frame(d);
            pos = 0;
            next_code = 0;
            last_code = NO_CODE;
            crc = 0xFFFFu;
            if (ok) {
                *good = true;
                break;
            }
            continue;
        }
        if (pos >= HS_MAX_BODY) {
            d->overlong = true;
            continue;
        }
        crc3 = crc2;
        crc2 = crc1;
        crc1 = crc;
        crc = hs_crc16_update(crc, c);
        if (pos == next_code) {
            last_code = pos;
            next_code = (uint8_t)(pos + c);
            c = 0x00; /* the zero this code stands for */
            if (!pos) { /* the first code stands for none */
                pos = 1;
                continue;
            }
        }
        raw[pos - 1u] = c;
        pos++;
    }
    d->pos = pos;
    d->next_code = next_code;
    d->last_code = last_code;
    d->crc = crc;
    d->crc1 = crc1;
    d->crc2 = crc2;
    d->crc3 = crc3;
    return i;
}

bool hs_frame_rx(hs_frame_decoder_t *d, uint8_t byte)
{
    bool good;
    hs_frame_rx_buf(d, &byte, 1, &good);
    return good;
}

/* The body's bytes are laid out after the first code byte's slot, then COBS
 * is done in place (a zero becomes the step to the next one), then the CRC
 * over the bytes as sent: a body is shorter than one COBS block
 * (HS_MAX_BODY < 254), so a block ends only at a zero or at the end. About 35
 * cycles a byte on the AVR, 21 of them the CRC (60 for the pointer-chasing
 * two-part loop this replaced; firmware/sim/profile.py). */
uint8_t hs_frame_encode(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                        uint8_t *out, uint8_t max)
{
    const uint8_t tail = HS_FRAME_TRAILER_LEN + 1u;
    /* body: one code byte more than seq, msg_id and the payload */
    if (len > HS_MAX_PAYLOAD || max < HS_FRAME_LEAD_DELIMITER + 1u + HS_FRAME_HEADER_LEN + len + tail)
        return 0;
    if (HS_FRAME_LEAD_DELIMITER)
        out[0] = HS_FRAME_DELIMITER;
    uint8_t *body = out + HS_FRAME_LEAD_DELIMITER;
    body[1] = seq;
    body[2] = msg_id;
    memcpy(body + 1u + HS_FRAME_HEADER_LEN, payload, len);
    const uint8_t n = (uint8_t)(1u + HS_FRAME_HEADER_LEN + len); /* COBS bytes */
    uint8_t code = 0;
    for (uint8_t k = 1; k < n; k++) {
        if (!body[k]) {
            body[code] = (uint8_t)(k - code);
            code = k;
        }
    }
    body[code] = (uint8_t)(n - code);
    uint16_t crc = hs_crc16(body, n);
    uint8_t *t = body + n;
    t[0] = (uint8_t)(MARK | (crc & 0x7Fu));
    t[1] = (uint8_t)(MARK | ((crc >> 7) & 0x7Fu));
    t[2] = (uint8_t)(MARK | (crc >> 14));
    t[3] = HS_FRAME_DELIMITER;
    return (uint8_t)(HS_FRAME_LEAD_DELIMITER + n + tail);
}
