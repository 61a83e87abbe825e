#include "frame.h"

#include <stddef.h>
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

/* The body bytes of a run: from the first, up to (not including) a delimiter
 * or a byte beyond HS_MAX_BODY, which are the caller's; returns how many it
 * took. Each is CRC'd (the value from before the newest three kept, since
 * those may be the trailer) and stored in raw[], a COBS code byte as the zero
 * it stands for. */
#if defined(__AVR__)
/* On the AVR, written out (an UPDATE frame is 60 host bytes): 29 cycles a byte,
 * with the CRC by crc16.c's table, where the C below took about 60 with the
 * table-free step (its Z register holds the state; firmware/sim/profile.py).
 * avr-gcc's calling convention: d in r24:r25, bytes in r22:r23, n in r20,
 * the count back in r24; r14-r17 and Y are saved, r1 is zero again at the
 * end. In registers: pos r18, next_code r19, last_code r21, crc r25:r24,
 * crc1 r23:r22, crc2 r15:r14, crc3 r17:r16, left r20, Y = raw - 1 + pos,
 * X the next byte. The same steps as the C version, which the native core
 * runs (tests/protocol). */
uint8_t hs_frame_body_run(hs_frame_decoder_t *d, const uint8_t *bytes, uint8_t n);
#define OFF(field) offsetof(hs_frame_decoder_t, field)
#define RAW_M1 (OFF(raw) - 1u)
_Static_assert(RAW_M1 <= 63u, "the decoder's scalars must stay within adiw/sbiw reach of raw[]");
__attribute__((used)) static void body_run_text(void)
{
    __asm__ __volatile__(
        ".pushsection .text.hs_frame_body_run,\"ax\",@progbits\n\t"
        ".global hs_frame_body_run\n"
        "hs_frame_body_run:\n\t"
        "push r14\n\t"
        "push r15\n\t"
        "push r16\n\t"
        "push r17\n\t"
        "push r28\n\t"
        "push r29\n\t"
        "push r20\n\t" /* n, for the count taken */
        "movw r26, r22\n\t"
        "movw r30, r24\n\t"
        "ldd r18, Z+%[pos]\n\t"
        "ldd r19, Z+%[next]\n\t"
        "ldd r21, Z+%[last]\n\t"
        "ldd r24, Z+%[crc]\n\t"
        "ldd r25, Z+%[crc]+1\n\t"
        "ldd r22, Z+%[crc1]\n\t"
        "ldd r23, Z+%[crc1]+1\n\t"
        "ldd r14, Z+%[crc2]\n\t"
        "ldd r15, Z+%[crc2]+1\n\t"
        "ldd r16, Z+%[crc3]\n\t"
        "ldd r17, Z+%[crc3]+1\n\t"
        "movw r28, r30\n\t"
        "adiw r28, %[raw_m1]\n\t"
        "add r28, r18\n\t"
        "adc r29, r1\n\t"
        "tst r20\n\t"
        "breq 9f\n"
        "1:\tld r0, X+\n\t"
        "tst r0\n\t"
        "breq 9f\n\t" /* a delimiter: the caller's */
        "cpi r18, %[max]\n\t"
        "brsh 9f\n\t" /* beyond the body: the caller's */
        "movw r16, r14\n\t" /* crc3 = crc2, crc2 = crc1, crc1 = crc */
        "movw r14, r22\n\t"
        "movw r22, r24\n\t"
        "mov r30, r25\n\t" /* crc = (T_hi[i] ^ lo) << 8 | T_lo[i], i = hi ^ c */
        "eor r30, r0\n\t"
        "ldi r31, hi8(%[table])\n\t"
        "lpm r1, Z\n\t"
        "eor r1, r24\n\t"
        "inc r31\n\t"
        "lpm r24, Z\n\t"
        "mov r25, r1\n\t"
        "cp r18, r19\n\t"
        "breq 3f\n" /* a COBS code byte */
        "2:\tst Y+, r0\n\t"
        "inc r18\n\t"
        "dec r20\n\t"
        "brne 1b\n\t"
        "rjmp 9f\n"
        "3:\tmov r21, r18\n\t" /* last_code = pos, next_code = pos + c */
        "mov r19, r18\n\t"
        "add r19, r0\n\t"
        "clr r0\n\t" /* the zero it stands for */
        "tst r18\n\t"
        "brne 2b\n\t"
        "ldi r18, 1\n\t" /* the first code stands for none */
        "adiw r28, 1\n\t"
        "dec r20\n\t"
        "brne 1b\n"
        "9:\tclr r1\n\t"
        "movw r30, r28\n\t" /* d = Y + 1 - pos - offsetof(raw) */
        "sub r30, r18\n\t"
        "sbc r31, r1\n\t"
        "sbiw r30, %[raw_m1]\n\t"
        "std Z+%[pos], r18\n\t"
        "std Z+%[next], r19\n\t"
        "std Z+%[last], r21\n\t"
        "std Z+%[crc], r24\n\t"
        "std Z+%[crc]+1, r25\n\t"
        "std Z+%[crc1], r22\n\t"
        "std Z+%[crc1]+1, r23\n\t"
        "std Z+%[crc2], r14\n\t"
        "std Z+%[crc2]+1, r15\n\t"
        "std Z+%[crc3], r16\n\t"
        "std Z+%[crc3]+1, r17\n\t"
        "pop r24\n\t" /* taken = n - left */
        "sub r24, r20\n\t"
        "pop r29\n\t"
        "pop r28\n\t"
        "pop r17\n\t"
        "pop r16\n\t"
        "pop r15\n\t"
        "pop r14\n\t"
        "ret\n\t"
        ".popsection"
        :
        : [pos] "I"(OFF(pos)), [next] "I"(OFF(next_code)), [last] "I"(OFF(last_code)), [crc] "I"(OFF(crc)),
          [crc1] "I"(OFF(crc1)), [crc2] "I"(OFF(crc2)), [crc3] "I"(OFF(crc3)), [raw_m1] "I"(RAW_M1),
          [max] "M"(HS_MAX_BODY), [table] "i"(hs_crc16_table));
}
#define body_run hs_frame_body_run
#else
static uint8_t body_run(hs_frame_decoder_t *d, const uint8_t *bytes, uint8_t n)
{
    /* The per-byte state lives in registers for the whole run. */
    uint8_t pos = d->pos, next_code = d->next_code, last_code = d->last_code;
    uint16_t crc = d->crc, crc1 = d->crc1, crc2 = d->crc2, crc3 = d->crc3;
    uint8_t *raw = d->raw;
    uint8_t i = 0;
    for (; i < n; i++) {
        uint8_t c = bytes[i];
        if (c == HS_FRAME_DELIMITER || pos >= HS_MAX_BODY)
            break;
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
#endif

uint8_t hs_frame_rx_buf(hs_frame_decoder_t *d, const uint8_t *bytes, uint8_t n, bool *good)
{
    uint8_t i = 0;
    *good = false;
    while (i < n) {
        /* a delimiter goes straight to its check: the run's entry costs the
         * latency path (a motion frame's last byte) more than the check */
        if (bytes[i] != HS_FRAME_DELIMITER) {
            i = (uint8_t)(i + body_run(d, bytes + i, (uint8_t)(n - i)));
            if (i == n)
                break;
            if (bytes[i] != HS_FRAME_DELIMITER) { /* beyond HS_MAX_BODY: dropped up to the delimiter */
                d->overlong = true;
                while (++i < n && bytes[i] != HS_FRAME_DELIMITER)
                    ;
                continue;
            }
        }
        i++; /* the delimiter */
        if (end_of_frame(d)) { /* which restarts the decoder */
            *good = true;
            break;
        }
    }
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
