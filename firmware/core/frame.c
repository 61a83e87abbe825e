#include "frame.h"

#include "crc16.h"

void hs_frame_decoder_init(hs_frame_decoder_t *d)
{
    hs_frame_counters_t zero = {0, 0, 0, 0, 0};
    d->len = 0;
    d->next_seq = 0;
    d->synced = false;
    d->overrun = false;
    d->started = false;
    hs_cobs_dec_reset(&d->cobs);
    d->count = zero;
}

static bool end_of_frame(hs_frame_decoder_t *d)
{
    uint8_t n = d->len;
    bool was_overrun = d->overrun;
    bool started = d->started;
    bool complete = hs_cobs_dec_complete(&d->cobs);

    d->len = 0;
    d->overrun = false;
    d->started = false;
    hs_cobs_dec_reset(&d->cobs);

    if (!started)
        return false;
    if (was_overrun) {
        d->count.overruns++;
        return false;
    }
    if (!complete || n < HS_FRAME_OVERHEAD) {
        d->count.framing_errors++;
        return false;
    }
    uint16_t crc = hs_crc16(d->raw, (uint16_t)(n - 2u));
    if ((uint8_t)crc != d->raw[n - 2] || (uint8_t)(crc >> 8) != d->raw[n - 1]) {
        d->count.crc_errors++;
        return false;
    }
    if (d->synced)
        d->count.lost += (uint8_t)(d->raw[0] - d->next_seq);
    d->synced = true;
    d->next_seq = (uint8_t)(d->raw[0] + 1u);
    d->count.ok++;
    d->len = n;
    return true;
}

bool hs_frame_rx(hs_frame_decoder_t *d, uint8_t byte)
{
    if (byte == 0x00)
        return end_of_frame(d);
    d->started = true;
    if (d->overrun)
        return false;
    uint8_t out[2];
    uint8_t k = hs_cobs_dec_put(&d->cobs, byte, out);
    for (uint8_t i = 0; i < k; i++) {
        if (d->len >= HS_FRAME_MAX_RAW) {
            d->overrun = true;
            return false;
        }
        d->raw[d->len++] = out[i];
    }
    return false;
}

uint8_t hs_frame_encode(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                        uint8_t *out, uint8_t max)
{
    if (len > HS_MAX_PAYLOAD)
        return 0;
    hs_cobs_enc_t e;
    uint16_t crc = hs_crc16_update(hs_crc16_update(HS_CRC16_INIT, seq), msg_id);
    if (max < 1u + HS_FRAME_LEAD_DELIMITER)
        return 0;
    if (HS_FRAME_LEAD_DELIMITER)
        *out = HS_FRAME_DELIMITER;
    hs_cobs_enc_begin(&e, out + HS_FRAME_LEAD_DELIMITER, (uint8_t)(max - HS_FRAME_LEAD_DELIMITER));
    hs_cobs_enc_put(&e, seq);
    hs_cobs_enc_put(&e, msg_id);
    for (uint8_t i = 0; i < len; i++) {
        crc = hs_crc16_update(crc, payload[i]);
        hs_cobs_enc_put(&e, payload[i]);
    }
    hs_cobs_enc_put(&e, (uint8_t)crc);
    hs_cobs_enc_put(&e, (uint8_t)(crc >> 8));
    uint8_t n = hs_cobs_enc_end(&e);
    return n ? (uint8_t)(n + HS_FRAME_LEAD_DELIMITER) : 0;
}
