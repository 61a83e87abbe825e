/* Host-link frames: COBS(seq, msg_id, payload, crc16 LE) then 0x00.
 *
 * The decoder takes one byte at a time and keeps only the decoded frame, so a
 * frame costs HS_FRAME_MAX_RAW bytes of SRAM. Every 0x00 ends a frame, good
 * or bad, so damage never spreads past the next delimiter and the frame after
 * it is always accepted. Empty frames (0x00 0x00, as the lead delimiter makes
 * between frames) are idle fill, not errors. */
#ifndef HS_FRAME_H
#define HS_FRAME_H

#include <stdbool.h>
#include <stdint.h>

#include "cobs.h"
#include "hs_proto.h"

#define HS_FRAME_OVERHEAD (HS_FRAME_HEADER_LEN + HS_FRAME_CRC_LEN)
#define HS_FRAME_MAX_RAW HS_MAX_RAW
/* Wire bytes of a frame with n payload bytes, delimiters included (n < 250). */
#define HS_FRAME_WIRE_LEN(n) ((n) + HS_FRAME_OVERHEAD + 2u + HS_FRAME_LEAD_DELIMITER)

typedef struct {
    uint32_t ok;
    uint32_t crc_errors;
    uint32_t framing_errors; /* COBS structure broken, or shorter than seq+id+crc */
    uint32_t overruns;       /* longer than HS_FRAME_MAX_RAW */
    uint32_t lost;           /* sequence numbers skipped between good frames */
} hs_frame_counters_t;

typedef struct {
    uint8_t raw[HS_FRAME_MAX_RAW];
    uint8_t len;       /* decoded bytes so far; after a good frame, its length */
    uint8_t next_seq;
    bool synced;       /* a good frame has been seen, so next_seq means something */
    bool overrun;      /* discarding until the next delimiter */
    bool started;      /* a non-zero byte arrived since the last delimiter */
    hs_cobs_dec_t cobs;
    hs_frame_counters_t count;
} hs_frame_decoder_t;

void hs_frame_decoder_init(hs_frame_decoder_t *d);
/* True when byte completed a good frame; read it with the accessors below
 * before the next call. */
bool hs_frame_rx(hs_frame_decoder_t *d, uint8_t byte);

static inline uint8_t hs_frame_seq(const hs_frame_decoder_t *d) { return d->raw[0]; }
static inline uint8_t hs_frame_msg_id(const hs_frame_decoder_t *d) { return d->raw[1]; }
static inline const uint8_t *hs_frame_payload(const hs_frame_decoder_t *d) { return d->raw + 2; }
static inline uint8_t hs_frame_payload_len(const hs_frame_decoder_t *d)
{
    return (uint8_t)(d->len - HS_FRAME_OVERHEAD);
}

/* Encodes one frame with its delimiter(s) into out. Returns the length, or 0 when
 * the payload exceeds HS_MAX_PAYLOAD or out is too small. */
uint8_t hs_frame_encode(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                        uint8_t *out, uint8_t max);

#endif
