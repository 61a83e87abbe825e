#include "frame.h"

#include "crc16.h"

#define MARK HS_FRAME_TRAILER_MARK

static void restart(hs_frame_decoder_t *d)
{
    d->len = 0;
    d->body = 0;
    d->crc = HS_CRC16_INIT;
    d->overlong = false;
    hs_cobs_dec_reset(&d->cobs);
}

void hs_frame_decoder_init(hs_frame_decoder_t *d)
{
    hs_frame_counters_t zero = {0, 0, 0, 0, 0};
    restart(d);
    d->frame_len = HS_FRAME_HEADER_LEN;
    d->next_seq = 0;
    d->gap = 0;
    d->synced = false;
    d->count = zero;
}

/* A body byte known not to be part of the trailer. */
static void take(hs_frame_decoder_t *d, uint8_t byte)
{
    uint8_t out[2];
    d->crc = hs_crc16_update(d->crc, byte);
    uint8_t k = hs_cobs_dec_put(&d->cobs, byte, out);
    for (uint8_t i = 0; i < k && d->len < HS_MAX_RAW; i++)
        d->raw[d->len++] = out[i];
}

static bool end_of_frame(hs_frame_decoder_t *d)
{
    const uint8_t *t = d->hold;
    uint8_t body = d->body;
    bool overlong = d->overlong;
    bool complete = hs_cobs_dec_complete(&d->cobs);
    uint16_t crc = d->crc;
    uint8_t n = d->len;

    restart(d);
    if (overlong) {
        d->count.overruns++;
        return false;
    }
    if (!body)
        return false;
    if (body < 1u + HS_FRAME_TRAILER_LEN || !(t[0] & t[1] & t[2] & MARK) || (t[2] & 0x7C) ||
        !complete || n < HS_FRAME_HEADER_LEN) {
        d->count.framing_errors++;
        return false;
    }
    uint16_t sent = (uint16_t)((t[0] & 0x7Fu) | ((t[1] & 0x7Fu) << 7) | ((uint16_t)(t[2] & 0x03u) << 14));
    if (sent != crc) {
        d->count.crc_errors++;
        return false;
    }
    d->gap = d->synced ? (uint8_t)(d->raw[0] - d->next_seq) : 0u;
    d->count.lost += d->gap;
    d->synced = true;
    d->next_seq = (uint8_t)(d->raw[0] + 1u);
    d->count.ok++;
    d->frame_len = n;
    return true;
}

bool hs_frame_rx(hs_frame_decoder_t *d, uint8_t byte)
{
    if (byte == HS_FRAME_DELIMITER)
        return end_of_frame(d);
    if (d->body >= HS_MAX_BODY) {
        d->overlong = true;
        return false;
    }
    if (d->body >= HS_FRAME_TRAILER_LEN)
        take(d, d->hold[0]);
    d->hold[0] = d->hold[1];
    d->hold[1] = d->hold[2];
    d->hold[2] = byte;
    d->body++;
    return false;
}

uint8_t hs_frame_encode(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                        uint8_t *out, uint8_t max)
{
    const uint8_t tail = HS_FRAME_TRAILER_LEN + 1u;
    if (len > HS_MAX_PAYLOAD || max < HS_FRAME_LEAD_DELIMITER + 1u + tail)
        return 0;
    uint8_t *body = out + HS_FRAME_LEAD_DELIMITER;
    hs_cobs_enc_t e;
    hs_cobs_enc_begin(&e, body, (uint8_t)(max - HS_FRAME_LEAD_DELIMITER - tail));
    hs_cobs_enc_put(&e, seq);
    hs_cobs_enc_put(&e, msg_id);
    for (uint8_t i = 0; i < len; i++)
        hs_cobs_enc_put(&e, payload[i]);
    uint8_t n = hs_cobs_enc_end(&e);
    if (!n)
        return 0;
    if (HS_FRAME_LEAD_DELIMITER)
        out[0] = HS_FRAME_DELIMITER;
    uint16_t crc = hs_crc16(body, n);
    body[n++] = (uint8_t)(MARK | (crc & 0x7Fu));
    body[n++] = (uint8_t)(MARK | ((crc >> 7) & 0x7Fu));
    body[n++] = (uint8_t)(MARK | (crc >> 14));
    body[n++] = HS_FRAME_DELIMITER;
    return (uint8_t)(n + HS_FRAME_LEAD_DELIMITER);
}
