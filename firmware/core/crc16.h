/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0. */
#ifndef HS_CRC16_H
#define HS_CRC16_H

#include <stdint.h>

uint16_t hs_crc16_update(uint16_t crc, uint8_t byte);
/* Whole buffer from the initial value 0xFFFF. */
uint16_t hs_crc16(const uint8_t *data, uint16_t len);

#endif
