#include "cobs.h"

void hs_cobs_enc_begin(hs_cobs_enc_t *e, uint8_t *out, uint8_t max)
{
    e->out = out;
    e->max = max;
    e->code_pos = 0;
    e->pos = 1;
    e->overflow = max < 1;
}

static void close_block(hs_cobs_enc_t *e)
{
    e->out[e->code_pos] = (uint8_t)(e->pos - e->code_pos);
    e->code_pos = e->pos++;
}

void hs_cobs_enc_put(hs_cobs_enc_t *e, uint8_t byte)
{
    if (e->overflow)
        return;
    if (e->pos >= e->max) {
        e->overflow = true;
        return;
    }
    if (byte == 0) {
        close_block(e);
        return;
    }
    e->out[e->pos++] = byte;
    if (e->pos - e->code_pos == 0xFF) {
        if (e->pos >= e->max) {
            e->overflow = true;
            return;
        }
        close_block(e);
    }
}

uint8_t hs_cobs_enc_end(hs_cobs_enc_t *e)
{
    if (e->overflow)
        return 0;
    e->out[e->code_pos] = (uint8_t)(e->pos - e->code_pos);
    return e->pos;
}
