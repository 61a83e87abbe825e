#ifndef HS_ISR_ASM_H
#define HS_ISR_ASM_H

/* Pieces of the hand-written UART interrupt handlers (uart_host.c, uart_bus.c).
 * Each handler is placed by ISR_VECTOR (its vector symbol from pins.h), marks
 * the CPU busy (pins.h, for the load figures) and saves what it uses with
 * ISR_SAVE, and leaves through ISR_RESTORE; their asm statement names the busy
 * pin as %[busy_io], %[busy_bit].
 *
 * Registers r2 to r5 belong to these handlers alone: the firmware is compiled
 * with -ffixed-r2 ... -ffixed-r5 (mk/firmware.mk HS_ISR_FIXED), so no C code
 * uses them, and no library code linked in does either (fw_size.py checks the
 * disassembly). Handlers never nest (none re-enables interrupts), so one set
 * serves them all: SREG is kept in r2 (1 cycle in, 1 out, where a push and pop
 * through r24 took 6 and 4 more for r24), Z in r4:r5 (one movw each way, where
 * two pushes and two pops took 8), and r3 is a scratch register. A handler
 * works in r3, r30 and r31 only (the two high ones take immediates). Against
 * the pushes of r24, r25, r30, r31 and SREG this saves 18 cycles a byte
 * (firmware/sim/profile.py; a telemetry READ has 42 such interrupts). The C
 * interrupt handlers (the timers) cannot touch r2-r5 either: they are compiled
 * with the same flags, and they cannot run inside these. */
#define ISR_VECTOR(vector) \
    ".pushsection .text." vector ",\"ax\",@progbits\n\t" \
    ".global " vector "\n" vector ":\n\t"

#define ISR_SAVE \
    "sbi %[busy_io], %[busy_bit]\n\t" \
    "in r2, __SREG__\n\t" \
    "movw r4, r30\n\t"

#define ISR_RESTORE \
    "movw r30, r4\n\t" \
    "out __SREG__, r2\n\t" \
    "reti\n\t"

#endif
