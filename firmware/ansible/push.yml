# Pushes a config, a calibration or a case to every box of the inventory at once, with
# the box's own checks (`ostd receive`: the bundle's rules, then `ostd check-config`),
# exactly as `ostd push` does for one box, and reports per box what was applied and what
# was refused:
#
#   ansible-playbook push.yml -e '{"ostd_items": ["lesson2/ostd.toml", "lesson2/case"]}'
#   ansible-playbook push.yml -e ostd_rollback=true
#
# Each item is a file or folder on this machine; it lands in the box's config folder
# under its own name, replacing the one of the same name. ostd_report (a file on this
# machine) receives the per-box result as JSON. A box that refused is a failed host, so
# the run's exit status is not 0 when any box refused.
- name: Push to the ostd boxes
  hosts: "{{ ostd_hosts | default('boxes') }}"
  gather_facts: false
  vars:
    ostd_items: []
    ostd_rollback: false
    ostd_report: ""
  tasks:
    - name: Check what was asked
      ansible.builtin.assert:
        that: ostd_rollback | bool or (ostd_items | length > 0)
        fail_msg: "nothing to push: give -e '{\"ostd_items\": [FILE or FOLDER, ...]}' or -e ostd_rollback=true"
      run_once: true
      delegate_to: localhost

    # One tar of the items, each under its own name, made once on this machine. Links are
    # kept as links, so that the box refuses them by name as it refuses any link.
    - name: Pack the bundle
      when: not (ostd_rollback | bool)
      run_once: true
      delegate_to: localhost
      block:
        - name: A folder for the bundle
          ansible.builtin.tempfile:
            state: directory
            suffix: .ostd-push
          register: ostd_local_tmp
        # tar's --directory is cumulative, so each item's folder is given absolute.
        - name: The bundle
          ansible.builtin.shell: >-
            tar --create --file {{ (ostd_local_tmp.path ~ '/bundle.tar') | quote }}
            {% for item in ostd_items %}{% set i = item | regex_replace('/+$', '') | realpath %}
            --directory={{ i | dirname | quote }} {{ i | basename | quote }}
            {% endfor %}
          changed_when: false

    - name: Send the bundle to the box
      when: not (ostd_rollback | bool)
      ansible.builtin.copy:
        src: "{{ ostd_local_tmp.path }}/bundle.tar"
        dest: "/tmp/ostd-push-{{ ostd_local_tmp.path | basename }}.tar"
        mode: "0600"

    - name: Check and switch on the box (ostd receive)
      ansible.builtin.shell: >-
        {% if ostd_rollback | bool %}ostd receive --rollback
        {% else %}ostd receive < /tmp/ostd-push-{{ ostd_local_tmp.path | basename }}.tar{% endif %}
      register: ostd_receive
      failed_when: false
      changed_when: ostd_receive.rc == 0

    - name: Remove the bundle from the box
      when: not (ostd_rollback | bool)
      ansible.builtin.file:
        path: "/tmp/ostd-push-{{ ostd_local_tmp.path | basename }}.tar"
        state: absent

    - name: Remove the bundle here
      when: not (ostd_rollback | bool)
      run_once: true
      delegate_to: localhost
      ansible.builtin.file:
        path: "{{ ostd_local_tmp.path }}"
        state: absent

    - name: What this box did
      ansible.builtin.set_fact:
        ostd_result:
          result: "{{ 'applied' if ostd_receive.rc == 0 else 'refused' }}"
          messages: "{{ ostd_receive.stdout_lines + ostd_receive.stderr_lines }}"

    - name: Report per box
      run_once: true
      delegate_to: localhost
      vars:
        ostd_results: "{{ dict(ansible_play_hosts_all | zip(ansible_play_hosts_all | map('extract', hostvars) |
                          map(attribute='ostd_result', default={'result': 'unreachable', 'messages': []}))) }}"
      block:
        - name: What each box did
          ansible.builtin.debug:
            msg: "{{ item.key }}: {{ item.value.result }}{{ (': ' ~ item.value.messages[-1]) if item.value.messages else '' }}"
          loop: "{{ ostd_results | dict2items }}"
          loop_control:
            label: "{{ item.key }}"
        - name: Write the report
          when: ostd_report | length > 0
          ansible.builtin.copy:
            content: "{{ ostd_results | to_nice_json }}\n"
            dest: "{{ ostd_report }}"
            mode: "0644"

    - name: A box that refused fails, with its messages
      when: ostd_receive.rc != 0
      ansible.builtin.fail:
        msg: "{{ ostd_receive.stdout_lines + ostd_receive.stderr_lines }}"
