#include "pins.h"

void pins_init(void)
{
    hs_de_off(); /* receive until the first transaction */
    HS_DE_DDR |= (uint8_t)(1u << HS_DE_BIT);
    hs_busy_on();
    HS_BUSY_DDR |= (uint8_t)(1u << HS_BUSY_BIT);
    HS_BUS_RX_PORT |= (uint8_t)(1u << HS_BUS_RX_BIT);
}
