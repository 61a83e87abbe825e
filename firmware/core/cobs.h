/* Consistent Overhead Byte Stuffing, streaming in both directions so that
 * neither side needs a second copy of a frame. Delimiters are the caller's
 * business. */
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

typedef struct {
    uint8_t left;  /* data bytes left in the current block; 0: next byte is a code */
    bool zero;     /* a 0x00 is owed before the next block (previous code < 0xFF) */
} hs_cobs_dec_t;

void hs_cobs_dec_reset(hs_cobs_dec_t *d);
/* Feeds one non-zero encoded byte. Returns how many raw bytes it yields (0, 1
 * or 2); they are written to out[0..]. */
uint8_t hs_cobs_dec_put(hs_cobs_dec_t *d, uint8_t byte, uint8_t out[2]);
/* At the delimiter: true when the frame ended exactly on a block boundary. */
bool hs_cobs_dec_complete(const hs_cobs_dec_t *d);

#endif
