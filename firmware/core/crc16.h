/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0. */
#ifndef HS_CRC16_H
#define HS_CRC16_H

#include <stdint.h>

/* Table-free byte step (a 512-byte table would sit in SRAM on the AVR unless
 * placed in PROGMEM, which the portable core cannot name), written in 8-bit
 * halves so that avr-gcc needs no 16-bit shifts: about 20 cycles a byte. */
static inline uint16_t hs_crc16_update(uint16_t crc, uint8_t byte)
{
    uint8_t x = (uint8_t)((crc >> 8) ^ byte);
    x ^= (uint8_t)(x >> 4);
    uint8_t hi = (uint8_t)((uint8_t)crc ^ (uint8_t)(x << 4) ^ (uint8_t)(x >> 3));
    uint8_t lo = (uint8_t)((uint8_t)(x << 5) ^ x);
    return (uint16_t)(((uint16_t)hi << 8) | lo);
}

/* Whole buffer from the initial value 0xFFFF. */
uint16_t hs_crc16(const uint8_t *data, uint16_t len);

#endif
