# generated from Makefile.j2 by cpgdesign 0.1.0, do not edit
# two_dof_rayleigh (float): host shared library (ctypes) and object, Cortex-M4F object.
NAME = two_dof_rayleigh
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes
ARM_CC ?= arm-none-eabi-gcc
M4_FLAGS ?= -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -std=c99 -O2 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes

all: lib$(NAME).so $(NAME).o

lib$(NAME).so: $(NAME).c $(NAME).h
	$(CC) $(CFLAGS) -fPIC -shared -o $@ $(NAME).c -lm

$(NAME).o: $(NAME).c $(NAME).h
	$(CC) $(CFLAGS) -c -o $@ $(NAME).c

m4: $(NAME)_m4.o

$(NAME)_m4.o: $(NAME).c $(NAME).h
	$(ARM_CC) $(M4_FLAGS) -c -o $@ $(NAME).c

clean:
	rm -f lib$(NAME).so $(NAME).o $(NAME)_m4.o

.PHONY: all m4 clean
