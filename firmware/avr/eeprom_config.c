#include "eeprom_config.h"

#include <avr/eeprom.h>
#include <stdint.h>

#define EE_CONFIG_ADDR 0u /* [len][image] */

static uint8_t image[1u + HS_CONFIG_IMAGE_MAX];
static uint8_t image_len; /* bytes of image[] to write; 0 = nothing queued */
static uint8_t image_pos;

bool eeprom_config_load(hs_config_t *cfg)
{
    uint8_t *ee = (uint8_t *)EE_CONFIG_ADDR;
    uint8_t len = eeprom_read_byte(ee);
    if (len <= HS_CONFIG_IMAGE_MAX) {
        eeprom_read_block(image, ee + 1, len);
        if (hs_config_deserialize(cfg, image, len))
            return true;
    }
    hs_config_defaults(cfg);
    return false;
}

void eeprom_config_store(const hs_config_t *cfg)
{
    uint8_t n = hs_config_serialize(cfg, image + 1, HS_CONFIG_IMAGE_MAX);
    if (n == 0)
        return;
    image[0] = n;
    image_len = (uint8_t)(n + 1u);
    image_pos = 0;
}

void eeprom_config_poll(void)
{
    if (image_pos >= image_len || !eeprom_is_ready())
        return;
    /* update: reads first and writes only a changed cell (wear, and time) */
    eeprom_update_byte((uint8_t *)EE_CONFIG_ADDR + image_pos, image[image_pos]);
    image_pos++;
}
