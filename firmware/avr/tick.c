#include "tick.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "idle.h"

#define TICK_PRESCALE 64u
#define TICK_HZ 1000u
#if F_CPU % (TICK_PRESCALE * TICK_HZ) != 0
#error "F_CPU is not a whole number of Timer0 counts per millisecond"
#endif

static volatile uint8_t tick_count; /* written only by the ISR */
static uint8_t tick_seen;

ISR(TIMER0_COMP_vect)
{
    IDLE_ISR_ENTER();
    tick_count++;
}

void tick_init(void)
{
    ASSR = 0; /* Timer0 from the system clock, not the 32 kHz TOSC input */
    TCNT0 = 0;
    OCR0 = (uint8_t)(F_CPU / (TICK_PRESCALE * TICK_HZ) - 1u);
    TIFR = (uint8_t)(1u << OCF0);
    TIMSK |= (uint8_t)(1u << OCIE0);
    /* CTC; on the ATmega128 Timer0 CS0 = 100 is clk/64 */
    TCCR0 = (uint8_t)((1u << WGM01) | (1u << CS02));
}

uint8_t tick_take_ms(void)
{
    uint8_t now = tick_count;
    uint8_t elapsed = (uint8_t)(now - tick_seen);
    tick_seen = now;
    return elapsed;
}
