/* Host-link frames (protocol/spec.toml [framing]):
 *
 *   00  COBS(seq msg_id payload)  T0 T1 T2  00
 *
 * T carries CRC-16/CCITT-FALSE over the COBS bytes as sent, 7+7+2 bits, each
 * trailer byte with bit 7 set so it is never 0x00. The CRC covers the COBS
 * bytes rather than the decoded ones because a damaged COBS code byte moves
 * zeros around and can defeat a CRC over the result.
 *
 * The decoder works in place: each body byte after the first is stored where
 * it arrives, a COBS code byte replaced by the 0x00 it stands for, so raw[]
 * holds the decoded frame. The CRC runs over every byte, and the value from before the newest
 * three is kept, since those may be the trailer. A frame costs HS_MAX_BODY - 1
 * bytes of SRAM and 29 cycles a byte on the AVR (the body loop in assembly,
 * frame.c), with little left for the delimiter. Every 0x00 ends a frame, good or bad: damage never spreads
 * past the next delimiter and the frame after it is accepted. Empty frames
 * (0x00 0x00, as the lead delimiter makes) are idle fill. */
#ifndef HS_FRAME_H
#define HS_FRAME_H

#include <stdbool.h>
#include <stdint.h>

#include "hs_proto.h"

/* Wire bytes of a frame with n payload bytes, both delimiters included (n + 2 < 254). */
#define HS_FRAME_WIRE_LEN(n) \
    (HS_FRAME_LEAD_DELIMITER + (n) + HS_FRAME_HEADER_LEN + 1u + HS_FRAME_TRAILER_LEN + 1u)

typedef struct {
    uint32_t ok;
    uint32_t crc_errors;
    uint32_t framing_errors; /* trailer marks, COBS structure, too short */
    uint32_t overruns;       /* more than HS_MAX_BODY bytes between delimiters */
    uint32_t lost;           /* sequence numbers skipped between good frames */
} hs_frame_counters_t;

typedef struct {
    /* scalars before raw[]: on the AVR they stay within one ldd/std offset */
    uint8_t pos;       /* body bytes since the last delimiter, up to HS_MAX_BODY */
    uint8_t next_code; /* position of the next COBS code byte */
    uint8_t last_code; /* position of the newest code byte */
    uint8_t frame_len; /* decoded length of the last good frame */
    uint16_t crc;      /* over every body byte */
    uint16_t crc3;     /* before the newest three bytes: over the COBS part if they are the trailer */
    uint16_t crc2, crc1;
    uint8_t next_seq;
    uint8_t gap;       /* seq numbers skipped before the last good frame */
    bool synced;       /* a good frame has been seen, so next_seq means something */
    bool overlong;
    hs_frame_counters_t count;
    uint8_t raw[HS_MAX_BODY - 1]; /* body byte i + 1 at raw[i]: the decoded frame, then T1 T2 */
} hs_frame_decoder_t;

void hs_frame_decoder_init(hs_frame_decoder_t *d);
/* Feeds up to n bytes and stops after one that completed a good frame (*good
 * set; read the frame with the accessors below before feeding more).
 * Returns how many bytes were taken. */
uint8_t hs_frame_rx_buf(hs_frame_decoder_t *d, const uint8_t *bytes, uint8_t n, bool *good);
/* One byte: true when it completed a good frame. */
bool hs_frame_rx(hs_frame_decoder_t *d, uint8_t byte);

/* The frame just accepted starts a new sequence (a HELLO from a restarted
 * host): the seq numbers it skipped were never sent, so they are not lost. */
static inline void hs_frame_new_sequence(hs_frame_decoder_t *d)
{
    d->count.lost -= d->gap;
    d->gap = 0;
}

static inline uint8_t hs_frame_seq(const hs_frame_decoder_t *d) { return d->raw[0]; }
static inline uint8_t hs_frame_msg_id(const hs_frame_decoder_t *d) { return d->raw[1]; }
static inline const uint8_t *hs_frame_payload(const hs_frame_decoder_t *d) { return d->raw + 2; }
static inline uint8_t hs_frame_payload_len(const hs_frame_decoder_t *d)
{
    return (uint8_t)(d->frame_len - HS_FRAME_HEADER_LEN);
}

/* Encodes one frame, delimiters included, into out. Returns the length, or 0
 * when the payload exceeds HS_MAX_PAYLOAD or out is too small. */
uint8_t hs_frame_encode(uint8_t seq, uint8_t msg_id, const uint8_t *payload, uint8_t len,
                        uint8_t *out, uint8_t max);

#endif
