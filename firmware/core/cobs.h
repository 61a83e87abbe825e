/* Consistent Overhead Byte Stuffing encoder, streaming so that a frame needs
 * no second copy (the frame decoder undoes COBS in place, see frame.h).
 * Delimiters are the caller's business. */
#ifndef HS_COBS_H
#define HS_COBS_H

#include <stdbool.h>
#include <stdint.h>

typedef struct {
    uint8_t *out;
    uint8_t max;
    uint8_t pos;      /* next free byte in out */
    uint8_t code_pos; /* where the current block's code byte goes */
    bool overflow;
} hs_cobs_enc_t;

void hs_cobs_enc_begin(hs_cobs_enc_t *e, uint8_t *out, uint8_t max);
void hs_cobs_enc_put(hs_cobs_enc_t *e, uint8_t byte);
/* Closes the last block; returns the encoded length, 0 if out was too small. */
uint8_t hs_cobs_enc_end(hs_cobs_enc_t *e);

#endif
