#include "idle.h"

#include <avr/interrupt.h>
#include <avr/sleep.h>

volatile uint8_t idle_woken;
volatile uint8_t idle_event;

/* SE stays set from here on: this file's SLEEP is the firmware's only one (the
 * datasheet's advice to set SE just before SLEEP guards against a stray one),
 * and nothing else writes MCUCR. Setting and clearing it around each sleep cost
 * 6 cycles a wake, and every interrupt that leaves the loop nothing (a bus or
 * host byte moved) wakes it: 193 of them for a full UPDATE at 1 Mbit/s
 * (firmware/sim/profile.py). */
void idle_init(void)
{
    set_sleep_mode(SLEEP_MODE_IDLE);
    sleep_enable();
    idle_event = 1; /* the first pass is a full one */
}

void idle_sleep(void)
{
    cli();
    while (!idle_woken) {
        hs_busy_off();
        sei(); /* the instruction after sei runs before any interrupt: no lost wake-up */
        sleep_cpu();
        cli();
    }
    sei();
    hs_busy_on();
}
