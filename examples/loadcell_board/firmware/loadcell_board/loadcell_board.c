/*
 * loadcell_board.c: an HX711 load-cell amplifier on an Arduino Uno (ATmega328P, 16 MHz),
 * streaming the frames of handshake_loadcell_board/codec.py (docs/devices.md, "The frame").
 *
 * Plain avr-libc, no Arduino core, so it builds with avr-gcc alone:
 *
 *   avr-gcc -mmcu=atmega328p -DF_CPU=16000000UL -Os -o loadcell_board.elf loadcell_board.c
 *   avr-objcopy -O ihex loadcell_board.elf loadcell_board.hex
 *   avrdude -p m328p -c arduino -P /dev/ttyACM0 -b 115200 -U flash:w:loadcell_board.hex
 *
 * Wiring: HX711 DT -> D2 (PD2), SCK -> D3 (PD3), VCC -> 5V, GND -> GND; the module's RATE pin
 * high for 80 samples a second (low: 10, and build with -DRATE_HZ=10).
 *
 * Every sample the HX711 signals ready (DT low) is read (24 bits, then one more clock for
 * channel A at gain 128), stamped with micros() at the moment DT fell, turned into
 * millinewtons with the cell's calibration (ZERO_COUNTS, COUNTS_PER_N: build with -D to set
 * them for your cell) and sent as one 15-byte frame. At reset, and on the line "V", the board
 * sends its banner. If DT stays high for a second (amplifier unplugged) it sends a fault frame
 * each second until samples come back.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>
#include <util/crc16.h>

#define FW_MAJOR 1 /* keep in step with FIRMWARE_VERSION in emulator.py */
#define FW_MINOR 0
#define FW_PATCH 0
#ifndef RATE_HZ
#define RATE_HZ 80
#endif
#define GAIN 128
#ifndef ZERO_COUNTS
#define ZERO_COUNTS 0L /* the cell's reading with nothing on it */
#endif
#ifndef COUNTS_PER_N
#define COUNTS_PER_N 8560L /* a 50 kg, 2 mV/V cell at 5 V excitation, gain 128 */
#endif
#define BAUD_UBRR 16 /* 115200 baud with U2X at 16 MHz, as the Arduino core sets it */
#define FAULT_PERIOD_US 1000000UL
#define ERROR_NO_AMPLIFIER 1

#define DT_BIT PD2
#define SCK_BIT PD3

static volatile uint16_t timer_overflows;

ISR(TIMER1_OVF_vect) { timer_overflows++; }

/* Microseconds since reset, wrapping at 2^32: Timer1 counts half-microseconds. */
static uint32_t micros32(void) {
    uint8_t sreg = SREG;
    cli();
    uint16_t ticks = TCNT1;
    uint16_t over = timer_overflows;
    if ((TIFR1 & _BV(TOV1)) && ticks < 0x8000) {
        over++; /* the overflow happened after cli(), its interrupt is still pending */
    }
    SREG = sreg;
    return ((uint32_t)over << 15) | (ticks >> 1);
}

static void uart_put(uint8_t byte) {
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = byte;
}

/* A5 5A, then the body (kind + payload), then its CRC-16/CCITT-FALSE, little-endian. */
static void send_frame(const uint8_t *body, uint8_t n) {
    uint16_t crc = 0xFFFF;
    uart_put(0xA5);
    uart_put(0x5A);
    for (uint8_t i = 0; i < n; i++) {
        crc = _crc_xmodem_update(crc, body[i]);
        uart_put(body[i]);
    }
    uart_put((uint8_t)crc);
    uart_put((uint8_t)(crc >> 8));
}

static void put_le(uint8_t *at, uint32_t value, uint8_t n) {
    for (uint8_t i = 0; i < n; i++) {
        at[i] = (uint8_t)(value >> (8 * i));
    }
}

static void send_banner(void) {
    const uint8_t body[] = {'B', 'L', 'C', FW_MAJOR, FW_MINOR, FW_PATCH, RATE_HZ, GAIN};
    send_frame(body, sizeof body);
}

static void send_sample(uint16_t seq, uint32_t t_us, int32_t force_mn) {
    uint8_t body[11];
    body[0] = 'D';
    put_le(body + 1, seq, 2);
    put_le(body + 3, t_us, 4);
    put_le(body + 7, (uint32_t)force_mn, 4);
    send_frame(body, sizeof body);
}

static void send_fault(uint8_t code) {
    const uint8_t body[] = {'E', code};
    send_frame(body, sizeof body);
}

/* One conversion: 24 bits MSB first, then a 25th clock selecting channel A, gain 128. SCK high
 * for over 60 us powers the HX711 down, so no interrupt may stretch a pulse. */
static int32_t hx711_read(void) {
    uint32_t value = 0;
    uint8_t sreg = SREG;
    cli();
    for (uint8_t i = 0; i < 25; i++) {
        PORTD |= _BV(SCK_BIT);
        __asm__ __volatile__("nop\n\tnop\n\tnop\n\tnop");
        if (i < 24) {
            value = (value << 1) | ((PIND >> DT_BIT) & 1);
        }
        PORTD &= ~_BV(SCK_BIT);
        __asm__ __volatile__("nop\n\tnop\n\tnop\n\tnop");
    }
    SREG = sreg;
    if (value & 0x800000UL) {
        value |= 0xFF000000UL; /* 24-bit two's complement */
    }
    return (int32_t)value;
}

static int32_t to_millinewtons(int32_t counts) {
    return (int32_t)(((int64_t)(counts - ZERO_COUNTS) * 1000) / COUNTS_PER_N);
}

/* The host's command line: "V" asks for the banner; anything else is ignored. */
static void read_commands(void) {
    static uint8_t line[8];
    static uint8_t n;
    while (UCSR0A & _BV(RXC0)) {
        uint8_t c = UDR0;
        if (c == '\n' || c == '\r') {
            if (n == 1 && line[0] == 'V') {
                send_banner();
            }
            n = 0;
        } else if (n < sizeof line) {
            line[n++] = c;
        }
    }
}

int main(void) {
    DDRD |= _BV(SCK_BIT);
    PORTD &= ~_BV(SCK_BIT); /* SCK low: the HX711 runs */
    DDRD &= ~_BV(DT_BIT);
    PORTD |= _BV(DT_BIT); /* pull-up: an unplugged amplifier reads "not ready" */

    TCCR1A = 0;
    TCCR1B = _BV(CS11); /* Timer1 at F_CPU / 8: 2 ticks a microsecond */
    TIMSK1 = _BV(TOIE1);

    UCSR0A = _BV(U2X0);
    UBRR0 = BAUD_UBRR;
    UCSR0B = _BV(RXEN0) | _BV(TXEN0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    sei();

    send_banner();
    uint16_t seq = 0;
    uint8_t was_ready = 0;
    uint32_t last_news = micros32();
    for (;;) {
        read_commands();
        uint8_t ready = !(PIND & _BV(DT_BIT));
        uint32_t now = micros32();
        if (ready && !was_ready) { /* DT just fell: a conversion is ready, stamp it now */
            int32_t counts = hx711_read();
            send_sample(seq++, now, to_millinewtons(counts));
            last_news = now;
            ready = 0; /* DT goes high again after the read */
        } else if (now - last_news >= FAULT_PERIOD_US) {
            send_fault(ERROR_NO_AMPLIFIER);
            last_news = now;
        }
        was_ready = ready;
    }
}
