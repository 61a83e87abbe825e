#include "hw_watchdog.h"

#include <avr/io.h>
#include <avr/wdt.h>

uint8_t hw_watchdog_reset_cause(void)
{
    uint8_t cause = MCUCSR;
    MCUCSR = 0;
    return cause;
}

void hw_watchdog_start(void)
{
    wdt_enable(WDTO_120MS);
}
