/* Reply timeout for the Dynamixel bus on Timer1 (CTC, clk/64: 4 us a count,
 * up to 262 ms). Started from the TXC interrupt when the last stop bit has
 * left; its compare-match interrupt flags the timeout. No busy loops. */
#ifndef HS_BUS_TIMER_H
#define HS_BUS_TIMER_H

#include <stdbool.h>
#include <stdint.h>

void bus_timer_init(void);
/* Interrupts must be off (called from USART1_TX_vect). Rounds up to 4 us. */
void bus_timer_start(uint16_t timeout_us);
/* Cancels the timer and any timeout it already flagged. */
void bus_timer_stop(void);
/* True once after the timeout fired. */
bool bus_timer_take_expired(void);

#endif
