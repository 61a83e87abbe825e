#include "crc16.h"

uint16_t hs_crc16(const uint8_t *data, uint16_t len)
{
    uint16_t crc = 0xFFFFu;
    while (len--)
        crc = hs_crc16_update(crc, *data++);
    return crc;
}
