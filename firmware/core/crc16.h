/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0. */
#ifndef HS_CRC16_H
#define HS_CRC16_H

#include <stdint.h>

/* Table-free byte step, written in 8-bit halves so that avr-gcc needs no
 * 16-bit shifts: about 20 cycles a byte, in registers only. The frame
 * decoder's C loop uses it (the native core's); on the AVR that loop is
 * written out in assembly with the table below (frame.c). */
static inline uint16_t hs_crc16_update(uint16_t crc, uint8_t byte)
{
    uint8_t x = (uint8_t)((crc >> 8) ^ byte);
    x ^= (uint8_t)(x >> 4);
    uint8_t hi = (uint8_t)((uint8_t)crc ^ (uint8_t)(x << 4) ^ (uint8_t)(x >> 3));
    uint8_t lo = (uint8_t)((uint8_t)(x << 5) ^ x);
    return (uint16_t)(((uint16_t)hi << 8) | lo);
}

/* Whole buffer from the initial value 0xFFFF, by a 512-byte table (crc16.c):
 * on the AVR in flash, 256-aligned and read with LPM, so that the index is
 * the low byte of the address: 21 cycles a byte against 29 for the step above
 * in a loop (firmware/sim/profile.py). The core names no AVR header: the
 * attribute and the LPMs are the compiler's own. */
#if defined(__AVR__)
#define HS_CRC16_TABLE_ATTR __attribute__((__progmem__, __aligned__(256)))
#else
#define HS_CRC16_TABLE_ATTR
#endif
extern const uint8_t hs_crc16_table[512];
uint16_t hs_crc16(const uint8_t *data, uint16_t len);

#endif
