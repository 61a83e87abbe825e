/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0. */
#ifndef HS_CRC16_H
#define HS_CRC16_H

#include <stdint.h>

/* A byte step from a 512-byte table (crc16.c). On the AVR it sits in flash,
 * 256-aligned, and is read with LPM: the index is the low byte of the
 * address, about 11 cycles a byte against 20 for the table-free step in
 * 8-bit halves this replaced (measured under simavr, firmware/sim/profile.py). The core
 * names no AVR header: the attribute and the LPMs are the compiler's own. */
#if defined(__AVR__)
#define HS_CRC16_TABLE_ATTR __attribute__((__progmem__, __aligned__(256)))
#else
#define HS_CRC16_TABLE_ATTR
#endif
extern const uint8_t hs_crc16_table[512];

static inline uint16_t hs_crc16_update(uint16_t crc, uint8_t byte)
{
    uint8_t i = (uint8_t)((uint8_t)(crc >> 8) ^ byte);
    uint8_t hi, lo;
#if defined(__AVR__)
    __asm__("mov r30, %[i]\n\t"
            "ldi r31, hi8(%[t])\n\t"
            "lpm %[hi], Z\n\t"
            "inc r31\n\t"
            "lpm %[lo], Z"
            : [hi] "=r"(hi), [lo] "=r"(lo)
            : [i] "r"(i), [t] "i"(hs_crc16_table)
            : "r30", "r31");
#else
    hi = hs_crc16_table[i];
    lo = hs_crc16_table[256u + i];
#endif
    return (uint16_t)((uint16_t)((uint8_t)(hi ^ (uint8_t)crc) << 8) | lo);
}

/* Whole buffer from the initial value 0xFFFF. */
uint16_t hs_crc16(const uint8_t *data, uint16_t len);

#endif
