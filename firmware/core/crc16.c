#include "crc16.h"

/* Table-free byte step: a 512-byte table would cost SRAM on the AVR unless
 * placed in PROGMEM, which the portable core cannot name. */
uint16_t hs_crc16_update(uint16_t crc, uint8_t byte)
{
    crc = (uint16_t)((crc >> 8) | (crc << 8));
    crc ^= byte;
    crc ^= (uint16_t)((crc & 0xFFu) >> 4);
    crc ^= (uint16_t)(crc << 12);
    crc ^= (uint16_t)((crc & 0xFFu) << 5);
    return crc;
}

uint16_t hs_crc16(const uint8_t *data, uint16_t len)
{
    uint16_t crc = 0xFFFFu;
    while (len--)
        crc = hs_crc16_update(crc, *data++);
    return crc;
}
