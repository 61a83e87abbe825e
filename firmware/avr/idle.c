#include "idle.h"

#include <avr/interrupt.h>
#include <avr/sleep.h>

volatile uint8_t idle_woken;
volatile uint8_t idle_event;

void idle_init(void)
{
    set_sleep_mode(SLEEP_MODE_IDLE);
    idle_event = 1; /* the first pass is a full one */
}

void idle_sleep(void)
{
    cli();
    while (!idle_woken) {
        hs_busy_off();
        sleep_enable();
        sei(); /* the instruction after sei runs before any interrupt: no lost wake-up */
        sleep_cpu();
        sleep_disable();
        cli();
    }
    sei();
    hs_busy_on();
}
